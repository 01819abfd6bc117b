"""Board letters drawn the way a video model that moves pixels draws them (a training augmentation).

A model that imagines a pick and place by moving pixels (ecsm_copy) draws each board letter as
the table letter's own pixels, resampled upright into its slot: softer than a rendered one,
with the table's color in its anti-aliased edge, a little off the slot's centre. Rendered
training frames never show such a letter, and the OCR trained on them alone read clear
imagined letters wrong (a copied G as C, B as S, H as M: the table-colored edge lightens the
gaps between strokes), which made the imagination check reject plans that spell the word.

So, in training keyframes, a placed letter is (with probability `COPY_SHARE`) replaced by its
copy from the video's first keyframe, where it still lies on the table: its slot is restored
from that keyframe (the board, empty), then the letter's pixels (those unlike the table around
it, grown from its middle) are moved onto the slot's centre, jittered, turned to read along
the board. The label stays: it is the same letter. The copy needs no model: the geometry comes
from the manifests (where each letter lies, at what angle, where the slots are).

The mask and the move follow `seepp.video.copy_model`'s composite (without its learned mask
correction); the OCR cannot import the video models (a layer above it), so the few lines are
repeated here, as is scene_state's image-plane angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import torch
from torch.nn import functional as F

from seepp.core.grammar import N_SLOTS
from seepp.data.frames import MODEL_SIZE
from seepp.data.keyframes import FrameSet
from seepp.ocr.augment import gaussian_blur
from seepp.sim.camera import object_pixels, slot_pixels

COPY_SHARE = 0.75  # of the placed letters of a training keyframe, those replaced by their copy
SOFTEN_MAX = 0.8  # pixels: the most a copy is blurred (with its mask)
JITTER_PX = 1.5  # how far off the slot's centre a copy lands (imagined letters' ink sits within 0.9 px of it, 9 in 10)
INK_DISTANCE, INK_SOFTNESS = 0.15, 0.03  # RGB distance from the table's color that is a letter (as copy_model)
DISC, SEED, GROW = 8.0, 4.0, 6  # pixels: a letter's window, the disc its mask grows from, and how far (as copy_model)
CLEAR = 5.5  # pixels around a slot's centre restored from the first keyframe (a board letter is about 9 px tall)
_AXIS = 0.03  # metres along a letter's reading direction, to find its angle in the image (as scene_state)


@dataclass
class CopySources:
    """Per frame of a FrameSet: the index of its video's first keyframe (-1: not a keyframe, or
    nothing placed), and per slot (row, column, turn) of the slot's letter in that keyframe
    (nan: the slot is empty)."""

    first: np.ndarray  # [n] int
    letters: np.ndarray  # [n, 4, 3] float32


def _angle(start: np.ndarray, end: np.ndarray) -> float:
    return math.atan2(end[0] - start[0], end[1] - start[1])


def copy_sources(frames: pa.Table, videos: list[dict], data: FrameSet) -> CopySources:
    """`data` must be `frame_set(frames, videos)`: the rows are matched by the same filter, in
    the table's order."""
    chosen = frames.filter(pc.is_in(frames["video_id"], pa.array([v["video_id"] for v in videos])))
    ids, keyframe_index = chosen["video_id"].to_pylist(), chosen["keyframe_index"].to_pylist()
    if len(ids) != len(data):
        raise ValueError(f"copy_sources: {len(ids)} frames for a FrameSet of {len(data)}")
    first_row = {vid: i for i, (vid, k) in enumerate(zip(ids, keyframe_index)) if k == 0}
    geometry = {}  # video id -> {(color, letter): (row, col, turn)}
    for video in videos:
        objects, slots = video["objects"], slot_pixels(video["board_pose"], MODEL_SIZE)
        start = object_pixels(objects, MODEL_SIZE)
        tips = object_pixels([{"x": o["x"] + _AXIS * math.cos(o["yaw"]), "y": o["y"] + _AXIS * math.sin(o["yaw"])}
                              for o in objects], MODEL_SIZE)
        board_angle = _angle(slots[0], slots[N_SLOTS - 1])
        geometry[video["video_id"]] = {(o["color"], o["letter"]): (*start[i], board_angle - _angle(start[i], tips[i]))
                                       for i, o in enumerate(objects)}
    first = np.full(len(data), -1, dtype=np.int64)
    letters = np.full((len(data), N_SLOTS, 3), np.nan, dtype=np.float32)
    for i, (vid, k) in enumerate(zip(ids, keyframe_index)):
        if not data.keyframe[i] or not k or vid not in first_row:
            continue
        for slot, cell in enumerate(data.boards[i]):
            if cell["letter"] is not None:
                letters[i, slot] = geometry[vid][(cell["color"], cell["letter"])]
        first[i] = first_row[vid] if not np.isnan(letters[i, :, 0]).all() else -1
    return CopySources(first, letters)


def _disc(points: torch.Tensor, radius: float) -> torch.Tensor:
    """[N, 2] -> [N, 1, 64, 64]: a soft disc of `radius` pixels around each point."""
    axis = torch.arange(MODEL_SIZE, dtype=torch.float32)
    rows, cols = torch.meshgrid(axis, axis, indexing="ij")
    distance = ((rows - points[:, 0, None, None]) ** 2 + (cols - points[:, 1, None, None]) ** 2).sqrt()
    return torch.sigmoid((radius - distance) / 0.5)[:, None]


def _moved(image: torch.Tensor, source: torch.Tensor, target: torch.Tensor, turn: torch.Tensor) -> torch.Tensor:
    """The pixels around `source` moved to centre on `target`, turned by `turn` (bilinear; zeros elsewhere)."""
    axis = torch.arange(MODEL_SIZE, dtype=torch.float32)
    rows, cols = torch.meshgrid(axis, axis, indexing="ij")
    dy, dx = rows - target[:, 0, None, None], cols - target[:, 1, None, None]
    cos, sin = torch.cos(-turn)[:, None, None], torch.sin(-turn)[:, None, None]
    x = source[:, 1, None, None] + cos * dx - sin * dy
    y = source[:, 0, None, None] + sin * dx + cos * dy
    grid = torch.stack([(2 * x + 1) / MODEL_SIZE - 1, (2 * y + 1) / MODEL_SIZE - 1], -1)
    return F.grid_sample(image, grid, mode="bilinear", padding_mode="zeros", align_corners=False)


def copy_letter(frame: torch.Tensor, first: torch.Tensor, source: torch.Tensor, target: torch.Tensor,
                turn: torch.Tensor, halo: torch.Tensor | None = None,
                soften: torch.Tensor | None = None) -> torch.Tensor:
    """frame, first [N, 3, 64, 64]: in each frame, the slot at `target` [N, 2] restored from
    `first` and the letter at `source` in `first` copied onto it, turned by `turn` [N]. `halo`
    [N] (0 or 1) grows the copy by a pixel of the table around the letter; `soften` [N] blurs the
    moved pixels and their mask by that sigma (a video model's decoder paints copies softer and
    bolder than the renderer: the letter's color bleeds onto the dark board)."""
    window = _disc(source, DISC)
    ring = (_disc(source, DISC + 3) - window) > 0.5
    table = torch.where(ring, first, torch.nan).flatten(2).nanmedian(2).values  # [N, 3]
    unlike = (first - table[:, :, None, None]).norm(dim=1, keepdim=True)
    ink = torch.sigmoid((unlike - INK_DISTANCE) / INK_SOFTNESS) * window
    held = ink * _disc(source, SEED)
    for _ in range(GROW):
        held = torch.minimum(F.max_pool2d(held, 3, 1, 1), ink)
    if halo is not None:
        held = torch.where(halo[:, None, None, None] > 0, F.max_pool2d(held, 3, 1, 1) * window, held)
    clear = _disc(target, CLEAR)
    emptied = frame * (1 - clear) + first * clear
    moved = _moved(torch.cat([first * held, held], 1), source, target, turn)
    if soften is not None:
        moved = gaussian_blur(moved, soften)
    return emptied * (1 - moved[:, 3:]) + moved[:, :3]


def paste_copies(images: torch.Tensor, index: torch.Tensor, all_images: torch.Tensor, sources: CopySources,
                 slot_centres: torch.Tensor, generator: torch.Generator, share: float = COPY_SHARE) -> torch.Tensor:
    """images [B, 3, 64, 64] (the frames `index` [B] of `all_images`), slot_centres [B, 4, 2]:
    each placed letter of a keyframe replaced by its copy with probability `share`."""
    first = torch.as_tensor(sources.first[index.numpy()])
    letters = torch.as_tensor(sources.letters[index.numpy()])  # [B, 4, 3]
    drawn = torch.rand(letters.shape[:2], generator=generator) < share
    chosen = (first[:, None] >= 0) & ~letters[..., 0].isnan() & drawn
    images = images.clone()
    for slot in range(N_SLOTS):  # one slot at a time: a frame's copies are made one after another
        rows = torch.nonzero(chosen[:, slot]).flatten()
        if len(rows) == 0:
            continue
        jitter = (torch.rand(len(rows), 2, generator=generator) * 2 - 1) * JITTER_PX
        halo = (torch.rand(len(rows), generator=generator) < 0.5).float()
        soften = torch.rand(len(rows), generator=generator) * SOFTEN_MAX
        images[rows] = copy_letter(images[rows], all_images[first[rows]], letters[rows, slot, :2],
                                   slot_centres[rows, slot].float() + jitter, letters[rows, slot, 2], halo, soften)
    return images
