"""Sampling a scene: the word's 4 objects, 2 distractors, the board's pose, and where
every letter lies, all from one random generator so a seed fixes the scene."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import shapely
from shapely.affinity import affine_transform, rotate, translate
from shapely.geometry import box

from seepp.core.errors import SeeppError
from seepp.core.grammar import COLORS, LETTERS, WORD_LENGTH, Obj
from seepp.sim.glyphs import glyph_outline
from seepp.sim.geometry import (
    BOARD_CENTER,
    BOARD_SIZE,
    LETTER_HEIGHT,
    SCATTER_X,
    SCATTER_Y,
    Pose2D,
    board_yaw,
)

N_DISTRACTORS = 2
SCENE_LETTERS = WORD_LENGTH + N_DISTRACTORS  # objects in every scene
BOARD_JITTER = (0.02, 0.03, 0.10)  # x, y (m) and yaw (rad) half-ranges of the board's pose
CLEARANCE = 0.012  # free gap kept around every letter, metres
_MAX_TRIES = 400


@dataclass(frozen=True)
class Placement:
    obj: Obj
    pose: Pose2D


@dataclass(frozen=True)
class Scene:
    word: str
    word_objects: tuple[Obj, ...]  # the object used for each letter of the word, in order
    placements: tuple[Placement, ...]  # all 6 objects, in a random order
    board: Pose2D


def _placed(shape: shapely.Geometry, pose: Pose2D) -> shapely.Geometry:
    """`shape`, given about the origin, turned by the pose's yaw and moved to its position."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return affine_transform(shape, (c, -s, s, c, pose.x, pose.y))


def footprint(obj: Obj, pose: Pose2D) -> shapely.Geometry:
    return _placed(glyph_outline(obj.letter, LETTER_HEIGHT), pose)


@lru_cache(maxsize=None)
def _kept_clear(letter: str) -> tuple[shapely.Geometry, float]:
    """The letter's footprint grown by CLEARANCE, at the origin, and the radius it fits in:
    buffered once per letter rather than at every sampled pose."""
    shape = glyph_outline(letter, LETTER_HEIGHT).buffer(CLEARANCE)
    return shape, shapely.hausdorff_distance(shape, shapely.Point(0, 0))  # its farthest point from the origin


def board_footprint(board: Pose2D) -> shapely.Geometry:
    length, depth, _ = BOARD_SIZE
    rect = box(-length / 2, -depth / 2, length / 2, depth / 2)
    return translate(rotate(rect, board.yaw, origin=(0, 0), use_radians=True), board.x, board.y)


def _pick(rng: np.random.Generator, options: list):
    return options[int(rng.integers(len(options)))]


def sample_scene(word: str, colors: tuple[str, ...], unseen_letters: frozenset[str],
                 rng: np.random.Generator) -> Scene:
    """A scene for `word`. Distractors avoid the unseen letters unless the word itself
    holds one, so a scene of the unseen split's training side never shows them."""
    used: set[Obj] = set()
    word_objects = []
    for letter in word:
        free = [c for c in colors if Obj(c, letter) not in used]
        if not free:
            raise SeeppError(f"{len(colors)} colors cannot give the letters of {word} distinct objects")
        obj = Obj(_pick(rng, free), letter)
        used.add(obj)
        word_objects.append(obj)
    letters = LETTERS if unseen_letters & set(word) else [ch for ch in LETTERS if ch not in unseen_letters]
    pool = [Obj(c, ch) for ch in letters for c in colors if Obj(c, ch) not in used]
    distractors = [pool[i] for i in rng.choice(len(pool), size=N_DISTRACTORS, replace=False)]

    jx, jy, jyaw = BOARD_JITTER
    board = Pose2D(
        BOARD_CENTER[0] + rng.uniform(-jx, jx),
        BOARD_CENTER[1] + rng.uniform(-jy, jy),
        board_yaw(rng.uniform(-jyaw, jyaw)),
    )
    objects = word_objects + distractors
    order = rng.permutation(len(objects))
    placements = _scatter([objects[i] for i in order], board, rng)
    return Scene(word, tuple(word_objects), placements, board)


def _scatter(objects: list[Obj], board: Pose2D, rng: np.random.Generator) -> tuple[Placement, ...]:
    """Rejection sampling of poses whose footprints keep CLEARANCE from each other and the board."""
    board_zone = board_footprint(board).buffer(CLEARANCE)
    for _ in range(_MAX_TRIES):
        taken: list[tuple[shapely.Geometry, Pose2D, float]] = []
        placements = []
        for obj in objects:
            clear, radius = _kept_clear(obj.letter)
            for _ in range(_MAX_TRIES):
                pose = Pose2D(rng.uniform(*SCATTER_X), rng.uniform(*SCATTER_Y), rng.uniform(-math.pi, math.pi))
                # shapes whose enclosing circles are apart cannot touch: the exact test only for the rest
                near = [other for other, p, r in taken if math.dist((pose.x, pose.y), (p.x, p.y)) < radius + r]
                if board_zone.distance(shapely.Point(pose.x, pose.y)) < radius:
                    near.append(board_zone)
                shape = _placed(clear, pose) if near else None
                if not any(shape.intersects(other) for other in near):
                    taken.append((shape or _placed(clear, pose), pose, radius))
                    placements.append(Placement(obj, pose))
                    break
            else:
                break  # this object found no room: start the whole layout again
        if len(placements) == len(objects):
            return tuple(placements)
    raise SeeppError("could not lay out the letters without overlap")


def scene_for_seed(word: str, seed: int) -> Scene:
    """A new scene for `word` from the dataset's sampler, any letter allowed: the one `--seed N` names
    (`seepp plan`, `imagine` and `spell` agree on it)."""
    return sample_scene(word, COLORS, frozenset(), np.random.default_rng(seed))
