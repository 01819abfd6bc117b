"""Frames as tensors, and fixed-size crops around points of them (the OCR's glyph reader
reads these, and the glyph CLIP is scored on them)."""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional as F

from seepp.data.frames import MODEL_SIZE

CROP = 16  # pixels on a side of a crop


def crops_at(images: torch.Tensor, centres: torch.Tensor, angles: torch.Tensor | None = None) -> torch.Tensor:
    """images [B, 3, 64, 64], centres [B, K, 2] (row, column in pixels) -> [B*K, 3, 16, 16];
    `angles` [B, K] (radians) turns each crop's window about its centre (training only)."""
    batch, k = centres.shape[:2]
    offsets = torch.arange(CROP, dtype=images.dtype, device=images.device) - (CROP - 1) / 2
    dy, dx = offsets[:, None], offsets[None, :]  # [16, 1], [1, 16]
    if angles is None:
        rows, cols = centres[..., 0, None, None] + dy, centres[..., 1, None, None] + dx
    else:
        cos, sin = angles.cos()[..., None, None], angles.sin()[..., None, None]
        rows = centres[..., 0, None, None] + dy * cos - dx * sin
        cols = centres[..., 1, None, None] + dy * sin + dx * cos
    to_unit = lambda p: (p + 0.5) / MODEL_SIZE * 2 - 1  # noqa: E731 (grid_sample's [-1, 1], align_corners=False)
    grid = torch.stack(torch.broadcast_tensors(to_unit(cols), to_unit(rows)), dim=-1)  # [B, K, 16, 16, (x, y)]
    # each image sampled once, its K windows stacked as one tall grid: copying the image K times cost
    # more than the sampling (the OCR reads 10 points of a frame, the copy model 12 views of a letter)
    crops = F.grid_sample(images, grid.reshape(batch, k * CROP, CROP, 2), mode="bilinear",
                          padding_mode="border", align_corners=False)  # [B, C, K*16, 16]
    return crops.view(batch, -1, k, CROP, CROP).transpose(1, 2).reshape(batch * k, -1, CROP, CROP)


def images_to_tensor(frames: np.ndarray) -> torch.Tensor:
    """[n, 64, 64, 3] uint8 -> [n, 3, 64, 64] float in [0, 1]."""
    return torch.from_numpy(np.ascontiguousarray(frames)).permute(0, 3, 1, 2).float().div_(255.0)
