"""The world a training frame shows, shifted in the image: the OCR's augmentation for a camera that is not
where it was, a table of another color and another light (issue 44: a camera turned 3 degrees and moved
2 cm, a table hue turned 30 degrees or letters 10 % larger left the inventory read exactly on 0 to 16 % of
the robustness suite's scenes, 96 % on its control).

Drawn in the image, not rendered: no frame of the robustness suite's renderer (seepp.sim.shifted) is
trained on, so the suite still measures how far these generic image shifts carry to a world rendered
otherwise (perspective, a table shaded in another hue, shadows). The zoom, move and hue were fixed before
any try, as a camera mounted again by hand might sit: the frame up to 30 % nearer or farther (with the
letters' apparent size), its height and width unequal by up to 5 %, moved up to 3 px (about 4 cm on the
table); the table any hue. The light was added after the first try, on the tuning seeds: with the rest
alone, the reader saw a letter on the bare table of dim frames. The font stays out (issue 44: kept out
of every augmentation), as does the board's pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch.nn import functional as F

from seepp.core.grammar import N_SLOTS
from seepp.data.frames import MODEL_SIZE
from seepp.ocr import model as ocr_model
from seepp.ocr.train import where_targets


@dataclass(frozen=True)
class WorldShift:
    """Each frame, with probability `share`, zoomed and moved; independently, with `table_share`, its
    table's hue turned by any angle, and with `light_share` its light scaled."""

    share: float = 0.5
    zoom: float = 1.3  # the most the frame is enlarged (or, 1 / zoom, reduced), log-uniform between
    aspect: float = 1.05  # the most its height and width scale apart
    shift_px: float = 3.0  # the most it moves along each axis
    table_share: float = 0.5
    table_spread: float = 0.08  # how far (RGB, 0-1) a pixel's color may lie from the table's and turn with it
    light_share: float = 0.5
    light: tuple[float, float] = (0.6, 1.2)  # the frame's light scaled between these (uniform)

    def __call__(self, images: torch.Tensor, targets: dict[str, torch.Tensor],
                 generator: torch.Generator) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """images [B, 3, 64, 64] in [0, 1] and their training targets (seepp.ocr.train) -> both shifted."""
        images = turn_table_hue(images, self.table_share, self.table_spread, generator)
        batch = images.shape[0]
        low, high = self.light
        light = low + (high - low) * torch.rand(batch, generator=generator)
        light = torch.where(torch.rand(batch, generator=generator) < self.light_share, light, 1.0)
        images = (images * light[:, None, None, None]).clamp(0, 1)
        chosen = torch.rand(batch, generator=generator) < self.share
        log_zoom = (torch.rand(batch, generator=generator) * 2 - 1) * math.log(self.zoom)
        log_aspect = (torch.rand(batch, generator=generator) * 2 - 1) * math.log(self.aspect)
        scale = torch.stack([log_zoom + log_aspect / 2, log_zoom - log_aspect / 2], -1).exp()  # (rows, cols)
        move = (torch.rand(batch, 2, generator=generator) * 2 - 1) * self.shift_px
        return _warp(images, scale, move, chosen), _moved_targets(targets, scale, move, chosen)


def turn_table_hue(images: torch.Tensor, share: float, spread: float, generator: torch.Generator) -> torch.Tensor:
    """The table, the frame's commonest color (its median: most of a frame is table), turned in hue by an
    angle drawn at random on a `share` of the frames; a pixel turns as far as its color is the table's
    (a Gaussian of `spread`), so letters, the board and the arm keep theirs."""
    batch = images.shape[0]
    angle = (torch.rand(batch, generator=generator) * 2 - 1) * math.pi
    angle = angle * (torch.rand(batch, generator=generator) < share)
    table = images.flatten(2).median(-1).values  # [B, 3]
    turned = torch.einsum("bij,bj->bi", hue_rotation(angle), table)
    near = torch.exp(-((images - table[..., None, None]) ** 2).sum(1, keepdim=True) / (2 * spread ** 2))
    return (images + near * (turned - table)[..., None, None]).clamp(0, 1)


def hue_rotation(angle: torch.Tensor) -> torch.Tensor:
    """[B] radians -> [B, 3, 3]: RGB turned about the grey axis (hue turned, lightness and saturation kept)."""
    cos, sin = angle.cos()[:, None, None], angle.sin()[:, None, None]
    cross = torch.tensor([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 1.0, 0.0]]) / math.sqrt(3)
    return cos * torch.eye(3) + (1 - cos) / 3 * torch.ones(3, 3) + sin * cross


def _warp(images: torch.Tensor, scale: torch.Tensor, move: torch.Tensor, chosen: torch.Tensor) -> torch.Tensor:
    """A pixel p of the input lands at c + scale * (p - c) + move (c the frame's centre); the frames not
    chosen are returned as they were, to the bit."""
    if not chosen.any():
        return images
    theta = torch.zeros(int(chosen.sum()), 2, 3, dtype=images.dtype)
    s, m = scale[chosen], move[chosen] * 2 / MODEL_SIZE  # grid_sample's [-1, 1] units; theta is (x, y)
    theta[:, 0, 0], theta[:, 1, 1] = 1 / s[:, 1], 1 / s[:, 0]
    theta[:, 0, 2], theta[:, 1, 2] = -m[:, 1] / s[:, 1], -m[:, 0] / s[:, 0]
    grid = F.affine_grid(theta, list(images[chosen].shape), align_corners=False)
    out = images.clone()
    out[chosen] = F.grid_sample(images[chosen], grid, mode="bilinear", padding_mode="border", align_corners=False)
    return out


def _moved_targets(targets: dict[str, torch.Tensor], scale: torch.Tensor, move: torch.Tensor,
                   chosen: torch.Tensor) -> dict[str, torch.Tensor]:
    """Every letter's and slot's place moved as its pixels were; a letter moved out of the frame is no
    longer read (no crop, no heat), and the heat map is drawn again from the places. The targets of the
    frames not chosen are returned as they were."""
    centre = (MODEL_SIZE - 1) / 2
    centres = centre + scale[:, None] * (targets["centres"] - centre) + move[:, None]
    inside = ((centres >= -0.5) & (centres < MODEL_SIZE - 0.5)).all(-1)
    valid = targets["glyph_valid"] & inside
    letters = valid & (targets["letters"] != ocr_model.EMPTY_LETTER) & targets["heat_valid"][:, None]
    heat = torch.zeros_like(targets["heat"])
    b, k = letters.nonzero(as_tuple=True)
    cells = ((centres[b, k] + 0.5) // ocr_model.HEAT_CELL).clamp(0, ocr_model.HEAT_CELLS - 1).long()
    heat[b, cells[:, 0], cells[:, 1]] = 1
    where = where_targets(centres[:, :N_SLOTS].clamp(0, MODEL_SIZE - 1))

    def pick(new, old):
        return torch.where(chosen.view(-1, *[1] * (new.dim() - 1)), new, old)

    return targets | {"centres": pick(centres, targets["centres"]), "glyph_valid": pick(valid, targets["glyph_valid"]),
                      "heat": pick(heat, targets["heat"]), "where": pick(where, targets["where"])}
