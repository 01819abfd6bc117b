"""Training the OCR on ground-truth frames: the data, the params, one plain loop."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Protocol

import numpy as np
import torch
from torch.nn import functional as F

from seepp.core.grammar import COLORS, LETTERS, N_SLOTS
from seepp.core.params import ReaderParams
from seepp.data.keyframes import FrameSet
from seepp.nn import training
from seepp.nn.crops import crops_at, images_to_tensor
from seepp.ocr import model as ocr_model
from seepp.ocr.augment import augment


class BatchPainter(Protocol):
    """Draws over a batch before it is augmented (`seepp.ocr.paste.CopyPainter`: letters as a pixel-moving
    video model draws them); `frames`: how many training frames it may draw on."""

    frames: int

    def __call__(self, images: torch.Tensor, index: torch.Tensor, all_images: torch.Tensor,
                 slot_centres: torch.Tensor, generator: torch.Generator) -> torch.Tensor: ...


class BatchShift(Protocol):
    """Moves a batch's pixels and its targets with them (`seepp.ocr.world_shift.WorldShift`)."""

    def __call__(self, images: torch.Tensor, targets: dict[str, torch.Tensor],
                 generator: torch.Generator) -> tuple[torch.Tensor, dict[str, torch.Tensor]]: ...


def _targets(data: FrameSet) -> dict[str, torch.Tensor]:
    """Per frame: the 4 slots' classes and positions, up to 6 off-board letters' classes and
    positions (padded; `glyph_valid` says which are real), and the letter heat map."""
    n, most = len(data), N_SLOTS + max(len(objects) for objects in data.scenes)
    letters = torch.full((n, most), ocr_model.EMPTY_LETTER, dtype=torch.long)
    colors = torch.full((n, most), ocr_model.EMPTY_COLOR, dtype=torch.long)
    centres = torch.zeros(n, most, 2)
    valid = torch.zeros(n, most, dtype=torch.bool)
    heat = torch.zeros(n, ocr_model.HEAT_CELLS, ocr_model.HEAT_CELLS)
    centres[:, :N_SLOTS] = torch.as_tensor(data.slot_pixels, dtype=torch.float32)
    valid[:, :N_SLOTS] = True
    for i in range(n):
        for slot, cell in enumerate(data.boards[i]):
            if cell["letter"] is not None:
                letters[i, slot], colors[i, slot] = LETTERS.index(cell["letter"]), COLORS.index(cell["color"])
        for j, (obj, row, col) in enumerate(data.off_board[i]):
            k = N_SLOTS + j
            letters[i, k], colors[i, k] = LETTERS.index(obj.letter), COLORS.index(obj.color)
            centres[i, k] = torch.tensor([row, col])
            valid[i, k] = True
        if data.keyframe[i]:  # every letter's centre, on the board or off it
            for row, col in centres[i][valid[i] & (letters[i] != ocr_model.EMPTY_LETTER)].tolist():
                heat[(i, *ocr_model.heat_cell(row, col))] = 1
    return {"letters": letters, "colors": colors, "centres": centres, "glyph_valid": valid, "heat": heat,
            "heat_valid": torch.as_tensor(data.keyframe), "where": where_targets(centres[:, :N_SLOTS])}


def where_targets(slot_centres: torch.Tensor, sigma_cells: float = 0.5) -> torch.Tensor:
    """[n, 4, 16, 16]: for each slot, a Gaussian over the cells around its centre, summing to 1."""
    cells = ocr_model.cell_centres()
    rows = slot_centres[..., 0, None] - cells  # [n, 4, 16]
    cols = slot_centres[..., 1, None] - cells
    weight = torch.exp(-(rows[..., :, None] ** 2 + cols[..., None, :] ** 2) / (2 * (ocr_model.CELL * sigma_cells) ** 2))
    return weight / weight.sum((2, 3), keepdim=True)


def training_loss(net: ocr_model.OcrNet, images: torch.Tensor, targets: dict[str, torch.Tensor],
                  generator: torch.Generator, jitter_px: float = 1.5,
                  locator_frames: int | None = None) -> dict[str, torch.Tensor]:
    """The locator learns where the slots and the letters are, on the first `locator_frames`
    images (all: None; the two nets share nothing, so this leaves the reader's training as it
    is); the glyph reader reads crops
    at the true places, jittered by up to jitter_px (about how far off the locator is),
    slot crops turned by up to 0.1 rad (the board's own yaw range) and the crops of letters
    off the board by any angle (they lie at any angle anyway: this multiplies the views)."""
    located = slice(locator_frames)
    slot_maps, heat = net.locator(images[located])
    parts = {"where": -(targets["where"][located] * slot_maps.clamp_min(1e-8).log()).sum((2, 3)).mean()}
    keyframes = targets["heat_valid"][located]
    parts["heat"] = (F.binary_cross_entropy_with_logits(heat[keyframes], targets["heat"][located][keyframes],
                                                        pos_weight=torch.tensor(10.0, device=heat.device))
                     if keyframes.any() else heat.sum() * 0)
    valid = targets["glyph_valid"].flatten()
    jitter = (torch.rand(targets["centres"].shape, generator=generator) * 2 - 1) * jitter_px
    angles = torch.rand(targets["centres"].shape[:2], generator=generator) * 2 * math.pi
    angles[:, :N_SLOTS] = (angles[:, :N_SLOTS] / math.pi - 1) * 0.1
    crops = crops_at(images, targets["centres"] + jitter.to(images.device), angles.to(images.device))
    letter_logits, color_logits = net.glyphs(crops[valid])
    parts["letter"] = F.cross_entropy(letter_logits, targets["letters"].flatten()[valid])
    parts["color"] = F.cross_entropy(color_logits, targets["colors"].flatten()[valid])
    parts["total"] = parts["where"] + parts["heat"] + parts["letter"] + parts["color"]
    return parts


def validation_score(net: ocr_model.OcrNet, data: FrameSet, device) -> float:
    """Percent of `data`'s keyframes read exactly: every slot (letter and color, or empty) and the
    inventory (as a set). What an epoch is chosen by, on the validation sides only."""
    net.eval()
    images = images_to_tensor(data.images)
    readings = [r for i in range(0, len(images), 256) for r in ocr_model.read(net, images[i:i + 256].to(device))]
    net.train()
    exact = sum(tuple(None if c["letter"] is None else (c["color"], c["letter"]) for c in board)
                == tuple(None if o is None else (o.color, o.letter) for o in reading.board)
                and set(reading.inventory) == set(scene)
                for reading, board, scene in zip(readings, data.boards, data.scenes))
    return round(100 * exact / len(readings), 3)


def train_ocr(data: FrameSet, params: ReaderParams, out_dir: Path, run=None, show_progress: bool = True,
              paint: BatchPainter | None = None, validation: FrameSet | None = None,
              shift: BatchShift | None = None) -> dict:
    """Train on `data` (augmented per batch, on the CPU, after `paint` draws over it and `shift` moves it)
    and save to out_dir/ocr.pt: the last epoch's weights, or with `validation` (keyframes) the epoch that
    reads them best. The network trains on CUDA where torch sees a GPU."""
    from seepp.core.progress import progress_bar

    torch.manual_seed(params.seed)
    generator = torch.Generator().manual_seed(params.seed)
    images = images_to_tensor(data.images)
    targets = _targets(data)
    device = training.device()
    net = ocr_model.OcrNet(params.locator_width, params.glyph_width, params.hidden).to(device)
    optimizer = training.adamw(net.parameters(), params.learning_rate, weight_decay=1e-4)
    steps_per_epoch = math.ceil(len(data) / params.batch_size)
    schedule = training.warmup_cosine(optimizer, params.epochs * steps_per_epoch)
    net.train()
    step, epoch_losses, scores, best = 0, [], [], None
    with progress_bar("ocr", total=params.epochs * steps_per_epoch, enabled=show_progress) as advance:
        for epoch in range(params.epochs):
            order = torch.randperm(len(data), generator=generator)
            losses = []
            for start in range(0, len(data), params.batch_size):
                batch = order[start:start + params.batch_size]
                inputs = images[batch] if paint is None else paint(
                    images[batch], batch, images, targets["centres"][batch, :N_SLOTS], generator)
                batch_targets = {k: v[batch] for k, v in targets.items()}
                if shift is not None:
                    inputs, batch_targets = shift(inputs, batch_targets, generator)
                inputs = augment(inputs, generator, params.blur_max, params.noise_max)
                parts = training_loss(net, inputs.to(device), {k: v.to(device) for k, v in batch_targets.items()},
                                      generator, locator_frames=params.locator_frames)
                optimizer.zero_grad()
                parts["total"].backward()
                optimizer.step()
                schedule.step()
                losses.append(parts["total"].item())
                if run is not None:
                    run.log_step(step, **{f"loss_{k}": v.item() for k, v in parts.items()},
                                 lr=schedule.get_last_lr()[0], epoch=epoch)
                step += 1
                advance()
            epoch_losses.append(float(np.mean(losses)))
            if validation is not None:
                scores.append(validation_score(net, validation, device))
                if scores[-1] >= max(scores):  # a tie goes to the later, longer-trained epoch
                    best = (epoch + 1, copy.deepcopy(net.state_dict()))
    if best is not None:
        net.load_state_dict(best[1])
    ocr_model.save(net.cpu(), Path(out_dir), {"trained_frames": len(data), "steps": step})
    return {"frames": len(data), "steps": step,
            "copied_letter_frames": 0 if paint is None else paint.frames,
            "epoch_losses": [round(v, 5) for v in epoch_losses],
            **({"validation_exact_per_epoch": scores, "epoch_kept": best[0]} if best is not None else {}),
            "parameters": sum(p.numel() for p in net.parameters())}
