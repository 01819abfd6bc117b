"""One episode: the arm executes a plan in a scene, and the camera records it.

Each action is a suction pick-and-place along Cartesian IK paths: home -> above the
letter -> down -> grasp -> up -> above the slot -> down -> release -> up -> home. The arm
returns exactly to its home configuration after every action, so keyframes show an
unoccluded board and differ only where a letter moved.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from seepp.language.grammar import N_SLOTS, Action, Obj, apply_action
from seepp.sim.scene import Scene, board_footprint
from seepp.sim.world import (
    BOARD_SIZE, HOVER_Z, LETTER_THICKNESS, PANDA_HOME, SLOT_PITCH, World, slot_center,
)

GRASP_TOLERANCE = 0.01  # the suction cup must touch within 1 cm of the letter's centre
_SUBSTEP = 0.015  # metres of end-effector travel between IK solves
_YAW_WEIGHT = 0.05  # metres of "travel" per radian of wrist turn, for timing
_SLOT_TOLERANCE = 0.3  # a letter sits in a slot if within this fraction of the slot's size
_YAW_TOLERANCE = math.radians(15)


class EpisodeFailed(Exception):
    """The simulator's final state does not spell the word."""


@dataclass
class Frame:
    image: np.ndarray
    action_index: int | None  # None on the initial frame
    keyframe_index: int | None  # 0..4 on keyframes, None on dense-only frames
    board: list[Obj | None]  # what the simulator has in each slot


@dataclass
class Episode:
    scene: Scene
    actions: list[Action]
    frames: list[Frame]


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _yaw_of(world: World, orientation) -> float:
    m = world.client.getMatrixFromQuaternion(orientation)
    return math.atan2(m[3], m[0])  # direction of the tool's x axis in the table plane


def board_state(world: World, scene: Scene, carried: int | None = None) -> list[Obj | None]:
    """Which object rests in each slot, read from pybullet's poses."""
    board = scene.board
    slots: list[Obj | None] = [None] * N_SLOTS
    for i, placement in enumerate(scene.placements):
        if i == carried:
            continue
        (x, y, z), _ = world.letter_pose(i)
        if abs(z - BOARD_SIZE[2]) > 1e-3:
            continue
        dx, dy = x - board.x, y - board.y
        along = dx * math.cos(board.yaw) + dy * math.sin(board.yaw)
        across = -dx * math.sin(board.yaw) + dy * math.cos(board.yaw)
        slot = round(along / SLOT_PITCH + (N_SLOTS - 1) / 2)
        centre = (slot - (N_SLOTS - 1) / 2) * SLOT_PITCH
        upright = abs(_wrap(world.letter_yaw(i) - board.yaw)) < _YAW_TOLERANCE
        if (0 <= slot < N_SLOTS and abs(along - centre) < _SLOT_TOLERANCE * SLOT_PITCH
                and abs(across) < _SLOT_TOLERANCE * BOARD_SIZE[1] and upright):
            if slots[slot] is not None:
                raise EpisodeFailed(f"two letters in slot {slot}")
            slots[slot] = placement.obj
    return slots


def _path(waypoints: list[tuple[np.ndarray, float]]) -> list[tuple[np.ndarray, float, int]]:
    """Substeps (position, yaw, index of the waypoint reached) along straight segments."""
    steps = []
    for k in range(1, len(waypoints)):
        (p0, y0), (p1, y1) = waypoints[k - 1], waypoints[k]
        n = max(1, math.ceil(np.linalg.norm(p1 - p0) / _SUBSTEP))
        for i in range(1, n + 1):
            t = i / n
            steps.append((p0 + t * (p1 - p0), y0 + t * (y1 - y0), k if i == n else -1))
    return steps


def run_episode(world: World, scene: Scene, actions: list[Action], frames_per_action: int,
                dense: bool = True) -> Episode:
    """Execute `actions` in `scene`; frames_per_action frames per action, the last being
    the keyframe (only keyframes are rendered when dense is False)."""
    world.build(scene.board, [(p.obj, p.pose) for p in scene.placements])
    index = {p.obj: i for i, p in enumerate(scene.placements)}
    c = world.client
    home_pos, home_orn = world.suction_pose()
    home_pos, home_yaw = np.array(home_pos), _yaw_of(world, home_orn)
    board_top = BOARD_SIZE[2]
    board_area = board_footprint(scene.board)
    frames = [Frame(world.render(), None, 0, board_state(world, scene))]
    symbolic: list[Obj | None] = [None] * N_SLOTS

    for k, action in enumerate(actions):
        letter = index[action.obj]
        after = apply_action(symbolic, action)
        target = after.index(action.obj)
        symbolic = after
        (lx, ly, lz), _ = world.letter_pose(letter)
        sx, sy = slot_center(scene.board.x, scene.board.y, scene.board.yaw, target)
        turn = _wrap(scene.board.yaw - world.letter_yaw(letter))
        grasp_yaw = home_yaw - turn / 2  # split the wrist turn around its home angle
        place_yaw = grasp_yaw + turn
        top = lz + LETTER_THICKNESS
        waypoints = [
            (home_pos, home_yaw),
            (np.array([lx, ly, HOVER_Z]), grasp_yaw),
            (np.array([lx, ly, top]), grasp_yaw),  # 2: grasp
            (np.array([lx, ly, HOVER_Z]), grasp_yaw),
            (np.array([sx, sy, HOVER_Z]), place_yaw),
            (np.array([sx, sy, board_top + LETTER_THICKNESS]), place_yaw),  # 5: release
            (np.array([sx, sy, HOVER_Z]), place_yaw),
            (home_pos, home_yaw),
        ]
        steps = _path(waypoints)
        length = np.cumsum([
            np.linalg.norm(p - (steps[i - 1][0] if i else home_pos)) + _YAW_WEIGHT * abs(yaw - (steps[i - 1][1] if i else home_yaw))
            for i, (p, yaw, _) in enumerate(steps)
        ])
        frame_steps = {}  # substep -> frame number within the action, evenly spaced in travel
        previous = -1
        for j in range(frames_per_action):
            remaining = frames_per_action - 1 - j
            s = int(np.searchsorted(length, length[-1] * (j + 1) / frames_per_action - 1e-9))
            previous = min(max(s, previous + 1), len(steps) - 1 - remaining)
            frame_steps[previous] = j

        grip = None  # the letter's pose in the suction frame while carried
        for s, (position, yaw, reached) in enumerate(steps):
            if s == len(steps) - 1:
                world.set_arm(PANDA_HOME)
            else:
                world.move_suction(position, yaw)
            tool = world.suction_pose()
            if grip is not None:
                world.set_letter_pose(letter, *c.multiplyTransforms(*tool, *grip))
            if reached == 2:
                pos, orn = world.letter_pose(letter)
                contact = np.array([pos[0], pos[1], pos[2] + LETTER_THICKNESS])
                if np.linalg.norm(np.array(tool[0]) - contact) < GRASP_TOLERANCE:
                    grip = c.multiplyTransforms(*c.invertTransform(*tool), pos, orn)
            elif reached == 5 and grip is not None:
                (x, y, _), orn = world.letter_pose(letter)
                yaw_now = c.getEulerFromQuaternion(orn)[2]
                rest_z = board_top if board_area.contains(shapely.Point(x, y)) else 0.0
                world.set_letter_pose(letter, (x, y, rest_z), c.getQuaternionFromEuler((0, 0, yaw_now)))
                grip = None
            j = frame_steps.get(s)
            if j is not None and (dense or j == frames_per_action - 1):
                last = j == frames_per_action - 1
                frames.append(Frame(world.render(), k, k + 1 if last else None,
                                    board_state(world, scene, carried=letter if grip is not None else None)))

    final = frames[-1].board
    if final != list(scene.word_objects):
        spelled = "".join(o.letter if o else "." for o in final)
        raise EpisodeFailed(f"board reads {spelled!r}, not {scene.word!r}")
    return Episode(scene, actions, frames)
