"""Board letters drawn the way a video model that moves pixels draws them (a training augmentation).

A model that imagines a pick and place by moving pixels (ecsm_copy) draws each board letter as
the table letter's own pixels, resampled upright into its slot: softer than a rendered one,
with the table's color in its anti-aliased edge, a little off the slot's centre. Rendered
training frames never show such a letter, and the OCR trained on them alone read clear
imagined letters wrong (a copied G as C, B as S, H as M: the table-colored edge lightens the
gaps between strokes), which made the imagination check reject plans that spell the word.

So, in training keyframes, a placed letter is (with probability `ocr.copy_share`) replaced by its
copy from the video's first keyframe, where it still lies on the table: its slot is restored
from that keyframe (the board, empty), then the letter's pixels (those unlike the table around
it, grown from its middle) are moved onto the slot's centre, jittered, turned to read along
the board (`ocr.copy_jitter_px`: imagined letters' ink sits within 0.9 px of the slot's centre,
9 times in 10). The label stays: it is the same letter. The copy needs no model: the geometry comes
from the manifests (where each letter lies, at what angle, where the slots are).

The mask and the move come from `seepp.nn.letter_pixels`, as in ecsm_copy's composite (without its
learned mask correction).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from seepp.core.grammar import N_SLOTS
from seepp.core.params import OcrParams
from seepp.data.frames import MODEL_SIZE
from seepp.data.keyframes import FrameSet
from seepp.nn.letter_pixels import DISC, dilate, disc, letter_mask, move_pixels
from seepp.ocr.augment import gaussian_blur
from seepp.sim.camera import board_angle, object_angles, object_pixels

CLEAR = 5.5  # pixels around a slot's centre restored from the first keyframe (a board letter is about 9 px tall)


@dataclass
class CopySources:
    """Per frame of a FrameSet: the index of its video's first keyframe (-1: not a keyframe, or
    nothing placed), and per slot (row, column, turn) of the slot's letter in that keyframe
    (nan: the slot is empty)."""

    first: np.ndarray  # [n] int
    letters: np.ndarray  # [n, 4, 3] float32


def copy_sources(videos: list[dict], data: FrameSet) -> CopySources:
    """`data`: frames of `videos` (manifest rows), as `frame_set` reads them."""
    ids, keyframe_index = data.video_ids, data.keyframe_index
    first_row = {vid: i for i, (vid, k) in enumerate(zip(ids, keyframe_index)) if k == 0}
    geometry = {}  # video id -> {(color, letter): (row, col, turn)}
    for video in videos:
        objects = video["objects"]
        start, angles = object_pixels(objects, MODEL_SIZE), object_angles(objects, MODEL_SIZE)
        along_board = board_angle(video["board_pose"], MODEL_SIZE)
        geometry[video["video_id"]] = {(o["color"], o["letter"]): (*start[i], along_board - angles[i])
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


def copy_letter(frame: torch.Tensor, first: torch.Tensor, source: torch.Tensor, target: torch.Tensor,
                turn: torch.Tensor, halo: torch.Tensor | None = None,
                soften: torch.Tensor | None = None) -> torch.Tensor:
    """frame, first [N, 3, 64, 64]: in each frame, the slot at `target` [N, 2] restored from
    `first` and the letter at `source` in `first` copied onto it, turned by `turn` [N]. `halo`
    [N] (0 or 1) grows the copy by a pixel of the table around the letter; `soften` [N] blurs the
    moved pixels and their mask by that sigma (a video model's decoder paints copies softer and
    bolder than the renderer: the letter's color bleeds onto the dark board)."""
    held, _ = letter_mask(first, source)
    if halo is not None:
        held = torch.where(halo[:, None, None, None] > 0, dilate(held) * disc(source, MODEL_SIZE, DISC),
                           held)
    clear = disc(target, MODEL_SIZE, CLEAR)
    emptied = frame * (1 - clear) + first * clear
    moved = move_pixels(torch.cat([first * held, held], 1), source, target, turn)
    if soften is not None:
        moved = gaussian_blur(moved, soften)
    return emptied * (1 - moved[:, 3:]) + moved[:, :3]


def paste_copies(images: torch.Tensor, index: torch.Tensor, all_images: torch.Tensor, sources: CopySources,
                 slot_centres: torch.Tensor, generator: torch.Generator, params: OcrParams) -> torch.Tensor:
    """images [B, 3, 64, 64] (the frames `index` [B] of `all_images`), slot_centres [B, 4, 2]:
    each placed letter of a keyframe replaced by its copy with probability `params.copy_share`."""
    first = torch.as_tensor(sources.first[index.numpy()])
    letters = torch.as_tensor(sources.letters[index.numpy()])  # [B, 4, 3]
    drawn = torch.rand(letters.shape[:2], generator=generator) < params.copy_share
    chosen = (first[:, None] >= 0) & ~letters[..., 0].isnan() & drawn
    images = images.clone()
    for slot in range(N_SLOTS):  # one slot at a time: a frame's copies are made one after another
        rows = torch.nonzero(chosen[:, slot]).flatten()
        if len(rows) == 0:
            continue
        jitter = (torch.rand(len(rows), 2, generator=generator) * 2 - 1) * params.copy_jitter_px
        halo = (torch.rand(len(rows), generator=generator) < 0.5).float()
        soften = torch.rand(len(rows), generator=generator) * params.copy_soften_max
        images[rows] = copy_letter(images[rows], all_images[first[rows]], letters[rows, slot, :2],
                                   slot_centres[rows, slot].float() + jitter, letters[rows, slot, 2], halo, soften)
    return images


@dataclass
class CopyPainter:
    """What `train_ocr` calls on each batch before augmenting it: `paste_copies` with these sources and
    params. The OCR stage trains with one; the judge, which never learns a model's drawing, without."""

    sources: CopySources
    params: OcrParams

    @property
    def frames(self) -> int:
        """How many training frames have letters that may be drawn as copies."""
        return int((self.sources.first >= 0).sum())

    def __call__(self, images: torch.Tensor, index: torch.Tensor, all_images: torch.Tensor,
                 slot_centres: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        return paste_copies(images, index, all_images, self.sources, slot_centres, generator, self.params)
