"""A plan executed by the scripted policy in pybullet, on a manifest video's own scene."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from seepp.core.grammar import N_SLOTS, Action, GrammarError, Obj, apply_action, board_word, execute_plan, parse_action
from seepp.core.plans import ground
from seepp.sim.episode import EpisodeFailed, run_episode
from seepp.sim.geometry import Pose2D
from seepp.sim.scene import Placement, Scene
from seepp.sim.world import World


def scene_from_video(video: dict) -> Scene:
    """The initial scene of a manifest video, as the simulator built it."""
    placements = tuple(Placement(Obj(o["color"], o["letter"]), Pose2D(o["x"], o["y"], o["yaw"]))
                       for o in video["objects"])
    pose = video["board_pose"]
    word_objects = tuple(execute_plan([parse_action(text) for text in video["plan"]]))  # in board order
    return Scene(video["word"], word_objects, placements, Pose2D(pose["x"], pose["y"], pose["yaw"]))


@dataclass
class Execution:
    """A plan executed by the scripted policy in pybullet."""

    executed: bool  # False: the plan names an object the scene lacks, or a step that cannot be done
    board: tuple[Obj | None, ...] | None  # pybullet's final board; None: not executed, or two letters in a slot
    keyframes: np.ndarray | None = None  # [5, H, W, 3] uint8, when executed with keyframes rendered

    def spells(self, word: str) -> bool:
        return self.board is not None and board_word(list(self.board)) == word


def execute_in_simulator(world: World, scene: Scene, actions: list[Action], by_color: bool,
                         word: str | None = None, keyframes: bool = True) -> Execution:
    """Ground the plan on the scene's objects (see `seepp.core.plans.ground`) and execute it with the
    scripted policy; with `word`, a plan whose own board does not spell it is not simulated (it cannot
    succeed); without `keyframes`, nothing is rendered (pybullet's board alone)."""
    grounded = ground(actions, [p.obj for p in scene.placements], by_color)
    if grounded is None:
        return Execution(False, None)
    board: list[Obj | None] = [None] * N_SLOTS
    try:
        for action in grounded:
            board = apply_action(board, action)
    except GrammarError:
        return Execution(False, None)
    if word is not None and (None in board or board_word(board) != word):
        return Execution(False, None)
    try:
        episode = run_episode(world, Scene(scene.word, tuple(board), scene.placements, scene.board), grounded, 1,
                              dense=False, check=False, render=keyframes)
    except EpisodeFailed:  # pybullet put two letters in one slot: no board to read
        return Execution(True, None)
    return Execution(True, tuple(episode.frames[-1].board),
                     np.stack([f.image for f in episode.frames]) if keyframes else None)


def spells_in_simulator(world: World, scene: Scene, actions: list[Action], by_color: bool) -> bool:
    """Execute the plan with the scripted policy on the scene; does pybullet's board spell the word?"""
    return execute_in_simulator(world, scene, actions, by_color, word=scene.word, keyframes=False).spells(scene.word)
