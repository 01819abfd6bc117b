"""A letter's own pixels, found and moved: what ecsm_copy imagines a pick and place with
(`seepp.video.copy_model`) and what the OCR's copied-letter augmentation draws
(`seepp.ocr.paste`). One module, so the two draw a copy the same way.

The mask needs no learning: pixels whose color is far from the table's (the median of a
ring around the letter's window), grown from the letter's middle through such pixels only,
so a neighbour that does not touch it stays behind. A caller may add a learned correction
to the color test (ecsm_copy's mask net does, for shadows and the board's edge).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch.nn import functional as F

DISC = 8.0  # pixels: a disc this wide around a letter's centre holds all of it (a W at any angle)
INK_DISTANCE, INK_SOFTNESS = 0.15, 0.03  # RGB distance (0..1 per channel) from the table's color that is a letter
SEED, GROW = 4.0, 6  # a letter's mask grows from a disc this wide at its middle, this many pixels out


def disc(points: torch.Tensor, size: int, radius: float) -> torch.Tensor:
    """[N, 2] -> [N, 1, size, size]: a soft disc of `radius` pixels around each point."""
    axis = torch.arange(size, device=points.device, dtype=torch.float32)
    rows, cols = torch.meshgrid(axis, axis, indexing="ij")
    distance = ((rows - points[:, 0, None, None]) ** 2 + (cols - points[:, 1, None, None]) ** 2).sqrt()
    return torch.sigmoid((radius - distance) / 0.5)[:, None]


def color_distance(pixels: torch.Tensor, color: torch.Tensor) -> torch.Tensor:
    """pixels [N, 3, ...], color [N, 3, ...] or [N, 3] -> [N, 1, ...]: each pixel's RGB distance from
    `color`. (Tensor.norm over the channel dimension ran 16 times slower on the CPU: a seventh of
    ecsm_copy's training step.) No gradient at distance 0: the frames carry none."""
    if color.dim() == 2:
        color = color.view(*color.shape, *(1,) * (pixels.dim() - 2))
    return (pixels - color).square().sum(1, keepdim=True).sqrt()


def dilate(mask: torch.Tensor) -> torch.Tensor:
    """F.max_pool2d(mask, 3, 1, 1) of a mask >= 0 [N, 1, H, W]. Without gradients as four maxima of
    shifted copies, which ran 6 times faster on the CPU than the pool's kernel on these 1-channel
    maps (most of the OCR's copy augmentation); with them the pool, whose backward is the cheaper."""
    if mask.requires_grad:
        return F.max_pool2d(mask, 3, 1, 1)
    padded = F.pad(mask, (1, 1, 1, 1))  # zeros: below no value of the mask
    rows = torch.maximum(torch.maximum(padded[..., :-2, :], padded[..., 1:-1, :]), padded[..., 2:, :])
    return torch.maximum(torch.maximum(rows[..., :-2], rows[..., 1:-1]), rows[..., 2:])


def letter_mask(frame: torch.Tensor, source: torch.Tensor,
                correction: Callable[[torch.Tensor], torch.Tensor] | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """frame [N, 3, H, W], source [N, 2] (row, col): the mask [N, 1, H, W] of the letter lying
    at `source` and the table's color [N, 3] around it. `correction(window)` -> logits
    [N, 1, H, W] added to the color test."""
    size = frame.shape[-1]
    window = disc(source, size, DISC)
    ring = (disc(source, size, DISC + 3) - window) > 0.5
    table = torch.where(ring, frame, torch.nan).flatten(2).nanmedian(2).values  # [N, 3]
    unlike = color_distance(frame, table)
    test = (unlike - INK_DISTANCE) / INK_SOFTNESS
    ink = torch.sigmoid(test if correction is None else test + correction(window)) * window
    lifted = ink * disc(source, size, SEED)
    for _ in range(GROW):
        lifted = torch.minimum(dilate(lifted), ink)
    return lifted, table


def move_pixels(image: torch.Tensor, source: torch.Tensor, target: torch.Tensor, turn: torch.Tensor) -> torch.Tensor:
    """image [N, C, H, W] -> [N, C, H, W]: the pixels around `source` [N, 2] (row, col) moved
    so that they centre on `target` and turned by `turn` [N] radians (a reading direction at
    angle a ends at a + turn, angles as atan2(d_row, d_col)). Elsewhere zeros."""
    size = image.shape[-1]
    axis = torch.arange(size, device=image.device, dtype=torch.float32)
    rows, cols = torch.meshgrid(axis, axis, indexing="ij")
    dy, dx = rows - target[:, 0, None, None], cols - target[:, 1, None, None]
    cos, sin = torch.cos(-turn)[:, None, None], torch.sin(-turn)[:, None, None]
    x = source[:, 1, None, None] + cos * dx - sin * dy
    y = source[:, 0, None, None] + sin * dx + cos * dy
    grid = torch.stack([(2 * x + 1) / size - 1, (2 * y + 1) / size - 1], -1)
    return F.grid_sample(image, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
