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

from seepp.core.grammar import N_SLOTS, Action, Obj, apply_action, board_word
from seepp.sim.scene import Scene, board_footprint
from seepp.sim.geometry import BOARD_SIZE, HOVER_Z, LETTER_THICKNESS, SLOT_PITCH, slot_center
from seepp.sim.world import PANDA_HOME, World

GRASP_TOLERANCE = 0.01  # the suction cup must touch within 1 cm of the letter's centre
_SUBSTEP = 0.015  # metres of end-effector travel between IK solves
_YAW_WEIGHT = 0.05  # metres of "travel" per radian of wrist turn, for timing
_SLOT_TOLERANCE = 0.3  # a letter sits in a slot if within this fraction of the slot's size
_YAW_TOLERANCE = math.radians(15)


class EpisodeFailed(Exception):
    """The simulator's final state does not spell the word."""


@dataclass
class Frame:
    image: np.ndarray | None  # None when the episode was run without rendering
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


def _path(waypoints: list[tuple[np.ndarray, float]]) -> list[tuple[np.ndarray, float, int, float]]:
    """Substeps along straight segments: (position, yaw, index of the waypoint reached
    there or -1, cumulative travel), travel counting wrist turns as well as metres."""
    steps, travel = [], 0.0
    for k in range(1, len(waypoints)):
        (p0, y0), (p1, y1) = waypoints[k - 1], waypoints[k]
        n = max(1, math.ceil(np.linalg.norm(p1 - p0) / _SUBSTEP))
        step_travel = (np.linalg.norm(p1 - p0) + _YAW_WEIGHT * abs(y1 - y0)) / n
        for i in range(1, n + 1):
            travel += step_travel
            steps.append((p0 + i / n * (p1 - p0), y0 + i / n * (y1 - y0), k if i == n else -1, travel))
    return steps


def _frame_steps(travel: list[float], n_frames: int) -> dict[int, int]:
    """Substep -> frame number: n_frames evenly spaced in travel, distinct, the last at the end."""
    chosen, previous = {}, -1
    for j in range(n_frames):
        s = int(np.searchsorted(travel, travel[-1] * (j + 1) / n_frames - 1e-9))
        previous = min(max(s, previous + 1), len(travel) - n_frames + j)
        chosen[previous] = j
    return chosen


def _grasp(world: World, letter: int, tool) -> tuple | None:
    """Suction: the letter's pose in the tool frame, or None if the cup missed its top."""
    position, orientation = world.letter_pose(letter)
    contact = np.array([position[0], position[1], position[2] + LETTER_THICKNESS])
    if np.linalg.norm(np.array(tool[0]) - contact) >= GRASP_TOLERANCE:
        return None
    c = world.client
    return c.multiplyTransforms(*c.invertTransform(*tool), position, orientation)


def _release(world: World, letter: int, board_area) -> None:
    """The letter drops flat onto whatever is under its centre: the board or the table."""
    c = world.client
    (x, y, _), orientation = world.letter_pose(letter)
    rest_z = BOARD_SIZE[2] if board_area.contains(shapely.Point(x, y)) else 0.0
    world.set_letter_pose(letter, (x, y, rest_z), c.getQuaternionFromEuler((0, 0, c.getEulerFromQuaternion(orientation)[2])))


def _action_geometry(world: World, scene: Scene, symbolic: list[Obj | None], action: Action,
                     letter: int, home_yaw: float):
    """Where the letter is grasped and the slot it goes to, with the wrist's yaw at each."""
    target = symbolic.index(action.obj)
    (lx, ly, lz), _ = world.letter_pose(letter)
    sx, sy = slot_center(scene.board.x, scene.board.y, scene.board.yaw, target)
    turn = _wrap(scene.board.yaw - world.letter_yaw(letter))
    grasp_yaw = home_yaw - turn / 2  # split the wrist turn around its home angle
    grasp = (np.array([lx, ly, lz + LETTER_THICKNESS]), grasp_yaw)
    place = (np.array([sx, sy, BOARD_SIZE[2] + LETTER_THICKNESS]), grasp_yaw + turn)
    return grasp, place


def run_episode(world: World, scene: Scene, actions: list[Action], frames_per_action: int,
                dense: bool = True, check: bool = True, render: bool = True) -> Episode:
    """Execute `actions` in `scene`. Dense: the arm follows its path, frames_per_action frames
    per action, the last being the keyframe. Otherwise only the 5 keyframes, which show the arm
    at home: each action is solved where a keyframe depends on it (IK at the grasp and the
    release, the letter carried rigidly from one to the other) and no path is traced. With
    `check`, EpisodeFailed unless pybullet's final board is the scene's word objects; without,
    the episode as it went (its last frame's board is pybullet's). Without `render`, the frames
    hold no image: a caller that only reads the board skips the camera, most of an episode's time."""
    image = world.render if render else lambda: None
    world.build(scene.board, [(p.obj, p.pose) for p in scene.placements])
    home_pos, home_orn = world.suction_pose()
    home_pos, home_yaw = np.array(home_pos), _yaw_of(world, home_orn)
    frames = [Frame(image(), None, 0, board_state(world, scene))]
    index = {p.obj: i for i, p in enumerate(scene.placements)}
    board_area = board_footprint(scene.board)
    symbolic: list[Obj | None] = [None] * N_SLOTS
    for k, action in enumerate(actions):
        letter = index[action.obj]
        symbolic = apply_action(symbolic, action)
        grasp, place = _action_geometry(world, scene, symbolic, action, letter, home_yaw)
        if dense:
            _follow_path(world, letter, grasp, place, home_pos, home_yaw, board_area, frames_per_action,
                         lambda j, carried, k=k: frames.append(Frame(
                             image(), k, k + 1 if j == frames_per_action - 1 else None,
                             board_state(world, scene, carried))))
        else:
            _jump(world, letter, grasp, place, board_area)
            frames.append(Frame(image(), k, k + 1, board_state(world, scene)))
    final = frames[-1].board
    if check and final != list(scene.word_objects):
        raise EpisodeFailed(f"board reads {board_word(final)!r}, not {scene.word!r}")
    return Episode(scene, actions, frames)


def _jump(world: World, letter: int, grasp, place, board_area) -> None:
    """The action's outcome without its path: a grasp the arm cannot reach, or that misses the
    letter's top, leaves the letter where it was (and the board check rejects the episode)."""
    grip = _grasp(world, letter, world.suction_pose()) if world.reach(*grasp) else None
    if grip is not None and world.reach(*place):
        world.set_letter_pose(letter, *world.client.multiplyTransforms(*world.suction_pose(), *grip))
        _release(world, letter, board_area)
    world.set_arm(PANDA_HOME)


def _follow_path(world: World, letter: int, grasp, place, home_pos, home_yaw, board_area,
                 frames_per_action: int, record) -> None:
    """home -> above the letter -> grasp -> up -> above the slot -> release -> up -> home, by
    Cartesian IK substeps; `record(j, carried)` at each of the action's frames_per_action frames."""
    (grasp_pos, grasp_yaw), (place_pos, place_yaw) = grasp, place
    hover = np.array([0.0, 0.0, HOVER_Z])
    waypoints = [
        (home_pos, home_yaw),
        (grasp_pos * [1, 1, 0] + hover, grasp_yaw),
        (grasp_pos, grasp_yaw),  # 2: grasp
        (grasp_pos * [1, 1, 0] + hover, grasp_yaw),
        (place_pos * [1, 1, 0] + hover, place_yaw),
        (place_pos, place_yaw),  # 5: release
        (place_pos * [1, 1, 0] + hover, place_yaw),
        (home_pos, home_yaw),
    ]
    steps = _path(waypoints)
    frame_steps = _frame_steps([travel for *_, travel in steps], frames_per_action)
    grip = None  # the letter's pose in the suction frame while carried
    for s, (position, yaw, reached, _) in enumerate(steps):
        if s == len(steps) - 1:
            world.set_arm(PANDA_HOME)
        else:
            world.move_suction(position, yaw)
        tool = world.suction_pose()
        if grip is not None:
            world.set_letter_pose(letter, *world.client.multiplyTransforms(*tool, *grip))
        if reached == 2:
            grip = _grasp(world, letter, tool)
        elif reached == 5 and grip is not None:
            _release(world, letter, board_area)
            grip = None
        j = frame_steps.get(s)
        if j is not None:
            record(j, letter if grip is not None else None)
