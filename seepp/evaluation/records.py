"""What the evaluation writes and the report reads: the image metrics and which way is better,
the showcase's index and the rows of its PNGs. No torch here, so the report loads none."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

from seepp.core.grammar import N_KEYFRAMES

HIGHER_IS_BETTER = {"mse": False, "psnr": True, "ssim": True, "lpips": False, "cvvdp_jod": True}
SHOWCASE_ROWS = ("truth", "truth_plan", "planner_plan")  # ground truth, along the true plan, along the planner's
SHOWCASE_INDEX = "showcase.json"


def split_rows(png: bytes) -> dict[str, np.ndarray]:
    """A showcase PNG -> row name -> its keyframes [5, H, W, 3] uint8."""
    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    size = image.shape[0] // len(SHOWCASE_ROWS)
    return {name: image[r * size:(r + 1) * size].reshape(size, N_KEYFRAMES, size, 3).transpose(1, 0, 2, 3)
            for r, name in enumerate(SHOWCASE_ROWS)}
