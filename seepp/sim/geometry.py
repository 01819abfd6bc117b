"""The world's geometry and its fixed camera, in metres and radians: what the simulator builds and
what the training code projects into the image. No pybullet here, so code that only needs where
things are (the OCR's and the video models' targets) does not load it."""

from __future__ import annotations

import math
from dataclasses import dataclass

from seepp.core.grammar import N_SLOTS

# Geometry, metres. The board sits next to the robot, the letters in front of it.
LETTER_HEIGHT = 0.105  # cap height: >= 8 px at 64x64 from the camera below
LETTER_THICKNESS = 0.015
SLOT_PITCH = 0.135
BOARD_SIZE = (N_SLOTS * SLOT_PITCH + 0.04, 0.15, 0.01)  # along the slots, across, thick
BOARD_CENTER = (0.40, 0.0)
SCATTER_X = (0.50, 0.72)  # where off-board letter centres may lie
SCATTER_Y = (-0.31, 0.31)
HOVER_Z = 0.22


# Near-top-down camera, image "up" toward the robot, so the board reads left to right.
CAMERA_EYE = (0.78, 0.0, 1.40)
CAMERA_TARGET = (0.50, 0.0, 0.0)
CAMERA_UP = (-1.0, 0.0, 0.0)
CAMERA_FOV = 32.0
CAMERA_NEAR, CAMERA_FAR = 0.1, 3.0  # clip planes, metres
LIGHT_DIRECTION = (0.5, 0.3, 1.0)


def board_yaw(yaw_offset: float) -> float:
    """World yaw of the board (and of an upright letter on it): slots run along world +y."""
    return math.pi / 2 + yaw_offset


def slot_center(board_x: float, board_y: float, yaw: float, slot: int) -> tuple[float, float]:
    along = (slot - (N_SLOTS - 1) / 2) * SLOT_PITCH
    return board_x + along * math.cos(yaw), board_y + along * math.sin(yaw)


@dataclass(frozen=True)
class Pose2D:
    x: float
    y: float
    yaw: float
