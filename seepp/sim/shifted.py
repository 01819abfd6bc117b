"""The world off its training distribution, for the robustness suite: another font or letter size, a
moved camera, other light, other colors of the table and the board, a board turned past its range, more
letters on the table.

A `Look` is what a frame shows differently; `ShiftedWorld` renders it. The geometry the episode works
with (poses, the board's slots, grasps) is the training world's, so pybullet's board after a plan is the
same in every look: only the pixels move. The empty Look renders as `World` does, to the bit (tested).
"""

from __future__ import annotations

import colorsys
import hashlib
import math
import os
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import matplotlib
import numpy as np
import shapely
from matplotlib.font_manager import FontProperties
from matplotlib.textpath import TextPath

from seepp.core.files import atomic_path
from seepp.core.grammar import LETTERS, Obj
from seepp.core.palette import BOARD_RGBA, RGB, TABLE_RGBA
from seepp.sim.geometry import (BOARD_SIZE, CAMERA_EYE, CAMERA_FAR, CAMERA_FOV, CAMERA_NEAR, CAMERA_TARGET,
                                CAMERA_UP, LETTER_HEIGHT, LETTER_THICKNESS, LIGHT_DIRECTION)
from seepp.sim.glyphs import _rings_to_polygons
from seepp.core.errors import SeeppError
from seepp.sim.scene import (_MAX_TRIES, BOARD_JITTER, CLEARANCE, Placement, Pose2D, Scene, _kept_clear, _placed,
                               _scatter, board_footprint, sample_scene)
from seepp.sim.world import World, pybullet

FONT_DIR = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
# Where clutter's extra letters lie: the table the camera shows whole (a letter's half height in from the
# frame's edges), past the training scatter (seepp.sim.geometry.SCATTER_X, SCATTER_Y), which has no room
# for 6 more letters CLEARANCE apart.
CLUTTER_REGION = ((0.48, 0.83), (-0.33, 0.33))
EXTRA_LAYOUTS = 20  # tries at laying a scene's extra letters before drawing another scene


@dataclass(frozen=True)
class Look:
    font: str | None = None  # a TTF file of matplotlib's fonts; None: the scene's DejaVu Sans Bold
    letter_scale: float = 1.0  # the letters' size, times the training one's
    camera_tilt: float = 0.0  # degrees the camera turns about its target, in the plane of x and z
    camera_shift: tuple[float, float] = (0.0, 0.0)  # metres the camera and its target move, x and y
    camera_fov: float = 0.0  # degrees added to the field of view
    light_turn: float = 0.0  # degrees the light's direction turns about the vertical
    light_scale: float = 1.0  # the light's color (pybullet's diffuse and specular light), times white
    shadows: bool = False
    hue_turn: float = 0.0  # degrees the table's and the board's hue turns
    board_turn: float = 0.0  # degrees the board turns past the training range of its yaw (its sign: which way)
    extra_objects: int = 0  # distractors on the table beside the training scene's 2


def _turned_hue(rgba: tuple, degrees: float) -> tuple:
    h, lightness, s = colorsys.rgb_to_hls(*rgba[:3])
    return (*colorsys.hls_to_rgb((h + degrees / 360) % 1.0, lightness, s), rgba[3])


@lru_cache(maxsize=None)
def font_outline(letter: str, height: float, font: str) -> shapely.MultiPolygon:
    """seepp.sim.glyphs.glyph_outline in another font: cap height `height`, centred on its bounding box."""
    prop = FontProperties(fname=str(FONT_DIR / font))
    cap = TextPath((0, 0), "H", size=1.0, prop=prop).get_extents().height
    geometry = shapely.unary_union(_rings_to_polygons(TextPath((0, 0), letter, size=height / cap,
                                                               prop=prop).to_polygons()))
    minx, miny, maxx, maxy = geometry.bounds
    geometry = shapely.affinity.translate(geometry, -(minx + maxx) / 2, -(miny + maxy) / 2)
    return shapely.MultiPolygon([geometry] if geometry.geom_type == "Polygon" else list(geometry.geoms))


def font_mesh_path(letter: str, height: float, font: str) -> Path:
    """An OBJ of the letter extruded from `font` (as glyphs.glyph_mesh_path), made once per machine."""
    cache = Path(os.environ.get("SEEPP_CACHE", Path.home() / ".cache" / "seepp")) / "glyphs"
    key = hashlib.sha1(f"{font}|{letter}|{height:.5f}|{LETTER_THICKNESS:.5f}".encode()).hexdigest()[:12]
    path = cache / f"{letter}-{key}.obj"
    if not path.exists():
        import trimesh

        mesh = trimesh.util.concatenate([trimesh.creation.extrude_polygon(p, LETTER_THICKNESS)
                                         for p in font_outline(letter, height, font).geoms])
        mesh.unmerge_vertices()
        with atomic_path(path) as tmp:
            tmp.write_text(trimesh.exchange.obj.export_obj(mesh, include_normals=True))
    return path


def _camera_pose(look: Look) -> tuple[tuple, tuple]:
    """(eye, target): the eye turned about the target by the tilt, both moved by the shift."""
    dx, dz = CAMERA_EYE[0] - CAMERA_TARGET[0], CAMERA_EYE[2] - CAMERA_TARGET[2]
    c, s = math.cos(math.radians(look.camera_tilt)), math.sin(math.radians(look.camera_tilt))
    sx, sy = look.camera_shift
    eye = (CAMERA_TARGET[0] + c * dx - s * dz + sx, CAMERA_EYE[1] + sy, CAMERA_TARGET[2] + s * dx + c * dz)
    return eye, (CAMERA_TARGET[0] + sx, CAMERA_TARGET[1] + sy, CAMERA_TARGET[2])


class ShiftedWorld(World):
    """World, rendering a Look."""

    def __init__(self, image_size: int, look: Look):
        super().__init__(image_size)
        self.look = look
        c = self.client
        eye, target = _camera_pose(look)
        self.view = c.computeViewMatrix(eye, target, CAMERA_UP)
        self.projection = c.computeProjectionMatrixFOV(CAMERA_FOV + look.camera_fov, 1.0, CAMERA_NEAR, CAMERA_FAR)
        turn = math.radians(look.light_turn)
        x, y, z = LIGHT_DIRECTION
        self.light = (x * math.cos(turn) - y * math.sin(turn), x * math.sin(turn) + y * math.cos(turn), z)
        if look.hue_turn:
            table = next(b for b in range(c.getNumBodies()) if b != self.robot)  # the only other body yet
            c.changeVisualShape(table, -1, rgbaColor=_turned_hue(TABLE_RGBA, look.hue_turn))
            length, depth, thick = BOARD_SIZE
            self._board_shape = c.createVisualShape(c.GEOM_BOX, halfExtents=(length / 2, depth / 2, thick / 2),
                                                    rgbaColor=_turned_hue(BOARD_RGBA, look.hue_turn))

    def _letter_shape(self, obj: Obj) -> int:
        look = self.look
        if look.font is None and look.letter_scale == 1.0:
            return super()._letter_shape(obj)
        if obj not in self._letter_shapes:
            c, height = self.client, LETTER_HEIGHT * look.letter_scale
            if look.font is None:
                from seepp.sim.glyphs import glyph_mesh_path
                mesh = glyph_mesh_path(obj.letter, height, LETTER_THICKNESS)
            else:
                mesh = font_mesh_path(obj.letter, height, look.font)
            self._letter_shapes[obj] = c.createVisualShape(c.GEOM_MESH, fileName=str(mesh),
                                                           rgbaColor=(*RGB[obj.color], 1.0))
        return self._letter_shapes[obj]

    def _camera(self):
        n, look = self.image_size, self.look
        extra = {} if look.light_scale == 1.0 else {"lightColor": (look.light_scale,) * 3}
        return self.client.getCameraImage(n, n, self.view, self.projection, renderer=pybullet.ER_TINY_RENDERER,
                                          lightDirection=self.light, shadow=int(look.shadows), **extra)


def _with_letters(scene: Scene, extra: list[Obj], rng: np.random.Generator) -> Scene | None:
    """The scene's layout untouched, `extra` letters laid around it (as seepp.sim.scene lays the training
    ones, CLEARANCE apart and off the board) anywhere on CLUTTER_REGION; None where EXTRA_LAYOUTS tries
    find no room (a crowded layout: the caller draws another scene)."""
    zone = board_footprint(scene.board).buffer(CLEARANCE)
    (x0, x1), (y0, y1) = CLUTTER_REGION
    for _ in range(EXTRA_LAYOUTS):
        taken = [_placed(_kept_clear(p.obj.letter)[0], p.pose) for p in scene.placements]
        added = []
        for obj in extra:
            clear = _kept_clear(obj.letter)[0]
            for _ in range(_MAX_TRIES):
                pose = Pose2D(rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-math.pi, math.pi))
                shape = _placed(clear, pose)
                if not shape.intersects(zone) and not any(shape.intersects(other) for other in taken):
                    taken.append(shape)
                    added.append(Placement(obj, pose))
                    break
            else:
                break  # no room for this one: lay all the extra letters again
        if len(added) == len(extra):
            return replace(scene, placements=scene.placements + tuple(added))
    return None


def shifted_scene(look: Look):
    """A scene sampler (seepp.data.render.render_video's `sample`): the training one's scene, with the board's
    yaw `look.board_turn` degrees past the training range (on the side of its sign, the letters scattered
    around it anew) and `look.extra_objects` more distractors (drawn as the training ones: a letter the split
    hides only beside a word holding one) laid around the training layout (a layout with no room for them:
    another scene drawn)."""
    def sample(word: str, colors, hidden, rng: np.random.Generator) -> Scene:
        for _ in range(_MAX_TRIES):
            scene = sample_scene(word, colors, hidden, rng)
            if look.board_turn:
                past = math.copysign(BOARD_JITTER[2] + math.radians(abs(look.board_turn)), look.board_turn)
                board = replace(scene.board, yaw=math.pi / 2 + past)
                scene = replace(scene, board=board, placements=_scatter([p.obj for p in scene.placements], board, rng))
            if not look.extra_objects:
                return scene
            letters = LETTERS if hidden & set(word) else [ch for ch in LETTERS if ch not in hidden]
            shown = {p.obj for p in scene.placements}
            pool = [Obj(c, ch) for ch in letters for c in colors if Obj(c, ch) not in shown]
            crowded = _with_letters(scene, [pool[i] for i in rng.choice(len(pool), size=look.extra_objects,
                                                                        replace=False)], rng)
            if crowded is not None:
                return crowded
        raise SeeppError(f"could not lay out {look.extra_objects} more letters without overlap")
    return sample
