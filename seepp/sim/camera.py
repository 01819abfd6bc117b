"""Where the board's slots appear in a frame, from the board's pose and the fixed camera.

Training only: it tells the board reader where it should have looked for each slot (an
auxiliary target for its attention). Reading a frame never uses it: the reader finds
the board in the pixels.
"""

from __future__ import annotations

import math

import numpy as np

from seepp.core.grammar import N_SLOTS
from seepp.sim.geometry import (
    BOARD_SIZE,
    CAMERA_EYE,
    CAMERA_FAR,
    CAMERA_FOV,
    CAMERA_NEAR,
    CAMERA_TARGET,
    CAMERA_UP,
    LETTER_THICKNESS,
    slot_center,
)


def view_matrix() -> np.ndarray:
    """[4, 4] world -> camera, as pybullet's computeViewMatrix builds it (in its float32)."""
    eye, target, up = (np.array(v, dtype=np.float32) for v in (CAMERA_EYE, CAMERA_TARGET, CAMERA_UP))
    forward = _normalized(target - eye)
    side = _normalized(np.cross(forward, _normalized(up)))
    up = np.cross(side, forward)
    view = np.eye(4, dtype=np.float32)
    view[0, :3], view[1, :3], view[2, :3] = side, up, -forward
    view[:3, 3] = -side @ eye, -up @ eye, forward @ eye
    return view.astype(np.float64)


def projection_matrix() -> np.ndarray:
    """[4, 4] camera -> clip space, as pybullet's computeProjectionMatrixFOV builds it (square images)."""
    near, far, two = np.float32(CAMERA_NEAR), np.float32(CAMERA_FAR), np.float32(2)
    projection = np.zeros((4, 4), dtype=np.float32)
    projection[0, 0] = projection[1, 1] = 1.0 / math.tan(math.radians(CAMERA_FOV) / 2)
    projection[2, 2], projection[2, 3] = (far + near) / (near - far), two * far * near / (near - far)
    projection[3, 2] = -1
    return projection.astype(np.float64)


def _normalized(v: np.ndarray) -> np.ndarray:
    return v / np.sqrt(np.float32(v @ v))


_VIEW, _PROJECTION = view_matrix(), projection_matrix()
_SLOT_Z = BOARD_SIZE[2] + LETTER_THICKNESS / 2  # half-way up a letter lying on the board
_AXIS = 0.03  # metres along a letter's reading direction, to find its angle in the image


def _project(points: np.ndarray, image_size: int) -> np.ndarray:
    """World points [m, 3] -> [m, 2] (row, column) in pixel-index coordinates: the centre
    of pixel (i, j) is (i, j), as for numpy indices."""
    clip = np.concatenate([points, np.ones((len(points), 1))], axis=1) @ (_PROJECTION @ _VIEW).T
    ndc = clip[:, :3] / clip[:, 3:]
    return np.stack([(1 - ndc[:, 1]) / 2 * image_size, (ndc[:, 0] + 1) / 2 * image_size], axis=1) - 0.5


def slot_pixels(board_pose: dict, image_size: int) -> np.ndarray:
    """[4, 2]: (row, column) of each slot's centre, left to right."""
    points = np.array([[*slot_center(board_pose["x"], board_pose["y"], board_pose["yaw"], k), _SLOT_Z]
                       for k in range(N_SLOTS)])
    return _project(points, image_size)


def object_pixels(objects: list[dict], image_size: int) -> np.ndarray:
    """[m, 2]: (row, column) of each letter lying on the table at its (x, y) (the manifests'
    objects column: where each letter starts)."""
    points = np.array([[o["x"], o["y"], LETTER_THICKNESS / 2] for o in objects]).reshape(-1, 3)
    return _project(points, image_size)


def _image_angle(start: np.ndarray, end: np.ndarray) -> float:
    return math.atan2(end[0] - start[0], end[1] - start[1])


def object_angles(objects: list[dict], image_size: int) -> list[float]:
    """Each table letter's reading direction (its local +x, from the manifests' yaw) in the
    image, in radians, atan2(d_row, d_col): the angle an upright copy of it must turn by."""
    start = object_pixels(objects, image_size)
    tips = object_pixels([{"x": o["x"] + _AXIS * math.cos(o["yaw"]), "y": o["y"] + _AXIS * math.sin(o["yaw"])}
                          for o in objects], image_size)
    return [_image_angle(start[i], tips[i]) for i in range(len(objects))]


def board_angle(board_pose: dict, image_size: int) -> float:
    """The board's reading direction (its first slot to its last) in the image, as object_angles."""
    slots = slot_pixels(board_pose, image_size)
    return _image_angle(slots[0], slots[N_SLOTS - 1])
