"""Judging plans: symbolically against the word, and by executing them in the simulator."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from seepp.core.grammar import N_SLOTS, Action, GrammarError, Obj, apply_action, board_word, execute_plan, parse_action
from seepp.core.numbers import percent
from seepp.sim.episode import EpisodeFailed, run_episode
from seepp.sim.scene import Placement, Scene
from seepp.sim.world import Pose2D, World

PAPER = {"action_success": 93.72, "task_success": 86.99}  # GPT-2-medium, 442 test words


def correct_actions(word: str, actions: list[Action]) -> int:
    """How many leading actions are executable and put the word's letter in their slot."""
    board: list[Obj | None] = [None] * N_SLOTS
    for n, action in enumerate(actions[:N_SLOTS]):
        try:
            board = apply_action(board, action)
        except GrammarError:
            return n
        if action.obj.letter != word[board.index(action.obj)]:
            return n
    return min(len(actions), N_SLOTS)


def is_valid(word: str, actions: list[Action]) -> bool:
    """A valid plan spells the word (colors aside: a blind planner cannot see them)."""
    return len(actions) == N_SLOTS and correct_actions(word, actions) == N_SLOTS


def scene_from_video(video: dict) -> Scene:
    """The initial scene of a manifest video, as the simulator built it."""
    placements = tuple(Placement(Obj(o["color"], o["letter"]), Pose2D(o["x"], o["y"], o["yaw"]))
                       for o in video["objects"])
    pose = video["board_pose"]
    word_objects = tuple(execute_plan([parse_action(text) for text in video["plan"]]))  # in board order
    return Scene(video["word"], word_objects, placements, Pose2D(pose["x"], pose["y"], pose["yaw"]))


def ground(actions: list[Action], scene: list[Obj], by_color: bool) -> list[Action] | None:
    """The plan with each object replaced by a scene object: the same color and letter
    (by_color), or else the same letter, preferring the named color. None if impossible."""
    chosen: dict[Obj, Obj] = {}
    grounded = []
    for action in actions:
        free = [o for o in scene if o not in chosen.values() and o.letter == action.obj.letter]
        exact = [o for o in free if o == action.obj]
        if not (exact if by_color else free):
            return None
        chosen[action.obj] = (exact or free)[0]
        reference = chosen.get(action.reference) if action.reference else None
        if action.reference and reference is None:
            return None
        grounded.append(Action(chosen[action.obj], action.slot, action.side, reference))
    return grounded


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
    """Ground the plan on the scene's objects (see `ground`) and execute it with the scripted policy;
    with `word`, a plan whose own board does not spell it is not simulated (it cannot succeed);
    without `keyframes`, nothing is rendered (pybullet's board alone)."""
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


def _evaluate_decoding(planner, world: World, train_words: set[str], test_videos: list[dict],
                       constrained: bool, advance) -> dict:
    from seepp.data.manifest import video_objects

    by_color = planner.scene_aware
    per_word: dict[str, tuple[int, bool]] = {}
    unparsed = simulated = color_steps = color_matches = 0
    valid_by_letters = {"repeated": [0, 0], "distinct": [0, 0]}  # [valid plans, videos]
    for video in test_videos:
        word, objects = video["word"], video_objects(video)
        actions = planner.plan(word, objects, constrained=constrained)[0]
        if actions is None:
            unparsed += 1
            actions = []
        if word not in per_word:  # the paper's unit: each unique test word once
            per_word[word] = (correct_actions(word, actions), is_valid(word, actions))
        tally = valid_by_letters["repeated" if len(set(word)) < len(word) else "distinct"]
        tally[0] += is_valid(word, actions)
        tally[1] += 1
        color_steps += len(actions)
        color_matches += sum(a.obj in objects for a in actions)
        simulated += bool(actions) and spells_in_simulator(world, scene_from_video(video), actions, by_color)
        advance()

    def summary(words):
        return {"words": len(words),
                "action_success": percent(sum(per_word[w][0] for w in words), N_SLOTS * len(words)),
                "task_success": percent(sum(per_word[w][1] for w in words), len(words))}

    metrics = {
        "test_words": summary(list(per_word)),
        "novel_test_words": summary([w for w in per_word if w not in train_words]),
        "unparsed_plans": unparsed,
        "simulator_spelled": percent(simulated, len(test_videos)),
        # per video, since a scene-aware planner must choose between a scene's same-letter objects
        "videos_by_letters": {kind: {"videos": n, "valid_plans": percent(valid, n)}
                              for kind, (valid, n) in valid_by_letters.items()},
    }
    if by_color:
        metrics["scene_color_match"] = percent(color_matches, color_steps)
    return metrics


def evaluate(planner, train_videos: list[dict], test_videos: list[dict], image_size: int,
             show_progress: bool = True) -> dict:
    """metrics/planner.json: the paper's measures on the test side's unique words, the
    same on words never seen in training, and every test video's plan executed by the
    scripted policy in pybullet on the video's own scene; for free (greedy) decoding,
    the language model alone, and for grammar-constrained decoding."""
    from seepp.core.progress import progress_bar

    train_words = {v["word"] for v in train_videos}
    world = World(image_size)
    try:
        with progress_bar("planner eval", total=2 * len(test_videos), enabled=show_progress) as advance:
            metrics = {mode: _evaluate_decoding(planner, world, train_words, test_videos, mode == "constrained", advance)
                       for mode in ("free", "constrained")}
    finally:
        world.close()
    return metrics | {"test_videos": len(test_videos),
                      "simulator_matched_by": "letter and color" if planner.scene_aware else "letter",
                      "paper": PAPER}
