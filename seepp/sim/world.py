"""The pybullet world: table, board, Franka Panda arm, letters, camera.

Kinematic simulation: the arm follows IK solutions (joint states are set, not driven by
motors), a grasped letter rides rigidly on the suction point, and a released letter
rests flat where it was let go. Every pose the dataset reports is read back from
pybullet, so a bad IK solution or a missed grasp shows up as a wrong board.
"""

from __future__ import annotations

import ctypes
import math
import os
import sys
from contextlib import contextmanager

import numpy as np


@contextmanager
def _c_output_silenced():
    """pybullet's C code prints banners ("pybullet build time", "argv[0]=") to the process's
    stdout and stderr, where they would corrupt --json output and one-line errors."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = {fd: os.dup(fd) for fd in (1, 2)}
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in saved:
            os.dup2(devnull, fd)
        yield
    finally:
        ctypes.CDLL(None).fflush(None)  # C stdio buffers when not on a terminal
        for fd, copy in saved.items():
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


with _c_output_silenced():
    import pybullet
import pybullet_data  # noqa: E402
from pybullet_utils.bullet_client import BulletClient  # noqa: E402

from seepp.core.grammar import N_SLOTS, Obj  # noqa: E402
from seepp.core.palette import BOARD_RGBA, RGB, SLOT_LINE_RGBA, TABLE_RGBA  # noqa: E402
from seepp.sim.geometry import (  # noqa: E402
    BOARD_SIZE,
    CAMERA_EYE,
    CAMERA_FAR,
    CAMERA_FOV,
    CAMERA_NEAR,
    CAMERA_TARGET,
    CAMERA_UP,
    LETTER_HEIGHT,
    LETTER_THICKNESS,
    LIGHT_DIRECTION,
    SLOT_PITCH,
    Pose2D,
)
from seepp.sim.glyphs import glyph_mesh_path  # noqa: E402

PANDA_URDF = "franka_panda/panda.urdf"
PANDA_ARM_JOINTS = 7
PANDA_SUCTION_LINK = 11  # panda_grasptarget, between the fingers
PANDA_HOME = (0.0, -0.6, 0.0, -2.4, 0.0, 1.9, 0.785)
_PANDA_LOWER = (-2.9, -1.76, -2.9, -3.07, -2.9, -0.0175, -2.9)
_PANDA_UPPER = (2.9, 1.76, 2.9, -0.0698, 2.9, 3.75, 2.9)
_REACH_SOLVES = 5  # IK solves from home toward a pose before it counts as unreachable
_PANDA_RANGE = tuple(u - lo for lo, u in zip(_PANDA_LOWER, _PANDA_UPPER))


class World:
    """One pybullet client in DIRECT mode (TinyRenderer, no display, no GPU).

    The table and the arm are loaded once; each scene swaps in its board and letters, whose
    visual shapes are cached, since parsing the arm's URDF and the glyph meshes anew cost
    more than rendering a keyframe. What a frame shows depends only on the scene."""

    def __init__(self, image_size: int):
        self.image_size = image_size
        with _c_output_silenced():
            self.client = BulletClient(connection_mode=pybullet.DIRECT)
        c = self.client
        c.setAdditionalSearchPath(pybullet_data.getDataPath())
        self.view = c.computeViewMatrix(CAMERA_EYE, CAMERA_TARGET, CAMERA_UP)
        self.projection = c.computeProjectionMatrixFOV(CAMERA_FOV, 1.0, CAMERA_NEAR, CAMERA_FAR)
        c.createMultiBody(0, -1, c.createVisualShape(c.GEOM_BOX, halfExtents=(0.7, 0.7, 0.02), rgbaColor=TABLE_RGBA),
                          (0.45, 0.0, -0.02))
        self.robot = c.loadURDF(PANDA_URDF, (0, 0, 0), useFixedBase=True)
        length, depth, thick = BOARD_SIZE
        self._board_shape = c.createVisualShape(c.GEOM_BOX, halfExtents=(length / 2, depth / 2, thick / 2),
                                                rgbaColor=BOARD_RGBA)
        # dividers between slots, painted on the board
        self._divider_shape = c.createVisualShape(c.GEOM_BOX, halfExtents=(0.002, depth / 2 - 0.01, 0.0005),
                                                  rgbaColor=SLOT_LINE_RGBA)
        self._letter_shapes: dict[Obj, int] = {}
        self._scene_bodies: list[int] = []
        self.letters: list[int] = []

    def close(self):
        self.client.disconnect()

    # --- building a scene -------------------------------------------------------------
    def _body(self, shape: int, position, yaw: float) -> int:
        body = self.client.createMultiBody(0, -1, shape, position, self.client.getQuaternionFromEuler((0, 0, yaw)))
        self._scene_bodies.append(body)
        return body

    def _letter_shape(self, obj: Obj) -> int:
        if obj not in self._letter_shapes:
            c = self.client
            mesh = str(glyph_mesh_path(obj.letter, LETTER_HEIGHT, LETTER_THICKNESS))
            self._letter_shapes[obj] = c.createVisualShape(c.GEOM_MESH, fileName=mesh, rgbaColor=(*RGB[obj.color], 1.0))
        return self._letter_shapes[obj]

    def build(self, board: Pose2D, objects: list[tuple[Obj, Pose2D]]):
        """A fresh scene: the previous one's board and letters are removed, the arm goes home."""
        for body in self._scene_bodies:
            self.client.removeBody(body)
        self._scene_bodies = []
        self.board = board
        thick = BOARD_SIZE[2]
        self._body(self._board_shape, (board.x, board.y, thick / 2), board.yaw)
        for k in range(N_SLOTS + 1):
            along = (k - N_SLOTS / 2) * SLOT_PITCH
            x, y = board.x + along * math.cos(board.yaw), board.y + along * math.sin(board.yaw)
            self._body(self._divider_shape, (x, y, thick + 0.0005), board.yaw)
        self.set_arm(PANDA_HOME)
        self.letters = [self._body(self._letter_shape(obj), (pose.x, pose.y, 0.0), pose.yaw) for obj, pose in objects]

    # --- the arm ----------------------------------------------------------------------
    def set_arm(self, joints):
        for j, q in enumerate(joints):
            self.client.resetJointState(self.robot, j, q)

    def arm_joints(self) -> tuple[float, ...]:
        return tuple(s[0] for s in self.client.getJointStates(self.robot, range(PANDA_ARM_JOINTS)))

    def suction_pose(self) -> tuple[tuple, tuple]:
        state = self.client.getLinkState(self.robot, PANDA_SUCTION_LINK, computeForwardKinematics=True)
        return state[4], state[5]

    def move_suction(self, position, yaw: float):
        """Solve IK from the current configuration (so motion stays continuous) and go there."""
        c = self.client
        orientation = c.getQuaternionFromEuler((math.pi, 0.0, yaw))
        q = c.calculateInverseKinematics(
            self.robot, PANDA_SUCTION_LINK, position, orientation,
            _PANDA_LOWER, _PANDA_UPPER, _PANDA_RANGE, self.arm_joints(),
            maxNumIterations=100, residualThreshold=1e-5,
        )
        self.set_arm(q[:PANDA_ARM_JOINTS])

    def reach(self, position, yaw: float, tolerance: float = 1e-3) -> bool:
        """Solve IK for the suction point at `position` (from home, no path) and go there;
        False when the arm cannot get within `tolerance` metres of it."""
        self.set_arm(PANDA_HOME)
        for _ in range(_REACH_SOLVES):  # each solve starts where the last one ended
            self.move_suction(position, yaw)
            if np.linalg.norm(np.subtract(self.suction_pose()[0], position)) < tolerance:
                return True
        return False

    # --- letters ----------------------------------------------------------------------
    def letter_pose(self, index: int) -> tuple[tuple, tuple]:
        return self.client.getBasePositionAndOrientation(self.letters[index])

    def set_letter_pose(self, index: int, position, orientation):
        self.client.resetBasePositionAndOrientation(self.letters[index], position, orientation)

    def letter_yaw(self, index: int) -> float:
        return self.client.getEulerFromQuaternion(self.letter_pose(index)[1])[2]

    # --- the camera -------------------------------------------------------------------
    def _camera(self):
        n = self.image_size
        return self.client.getCameraImage(
            n, n, self.view, self.projection, renderer=pybullet.ER_TINY_RENDERER,
            lightDirection=LIGHT_DIRECTION, shadow=0,
        )

    def render(self) -> np.ndarray:
        """An RGB uint8 image, image_size square."""
        n = self.image_size
        return np.asarray(self._camera()[2], dtype=np.uint8).reshape(n, n, 4)[:, :, :3].copy()

    def segmentation(self) -> np.ndarray:
        """The pybullet body id seen at each pixel (-1: background), for the same camera."""
        n = self.image_size
        return np.asarray(self._camera()[4]).reshape(n, n)
