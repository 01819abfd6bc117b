"""ecsm_copy's parts (seepp.video.copy_model assembles them): the finder's trunk and the glyph reader,
crops, the font templates and the ink test, and the geometry of feature cells and angles."""

from __future__ import annotations

import math
from functools import cache

import torch
from torch import nn
from torch.nn import functional as F

from seepp.core.grammar import COLORS, LETTERS
from seepp.data.frames import MODEL_SIZE
from seepp.nn.crops import crops_at  # the glyph reader's view (a board letter is about 9 px tall)
from seepp.nn.letter_pixels import INK_DISTANCE, SEED, color_distance, disc
from seepp.nn.training import channels_last
from seepp.video.glyph_prior import SCENE_FONT, SPRITE, letter_pixels, sprite

CELL = 2  # pixels per feature-map cell (64 px frames, 32x32 cells)
PROPOSALS = 8  # letters found per frame (6 in a scene)
READ_SHARE = 0.5  # of the letters in a training batch, those the reader is taught on
ANGLE_BINS = 36  # the reader's angles, 10 degrees apart: a distribution, so an N (the same turned by
# 180 degrees) can say both
ANGLE_VIEWS = 12  # crops a letter's angle is read from, turned 30 degrees apart (4 quarter turns left a J or Q upside down)
TURN_MARGIN = 0.02  # soft IoU by which the named letter's font template must fit its ink better turned by a
# quarter, half or three quarters of a turn to overrule the reader's angle (a Q's tail is worth about 0.045)
TEMPLATE_SHIFTS = (-1.0, -0.5, 0.0, 0.5, 1.0)  # pixels, each axis: how far the finder's point may be off centre
FOREIGN_INK, FOREIGN_SOFTNESS = 0.2, 0.01  # RGB distance from every mix of a letter's ink and the table's
# colors past which a pixel is another letter's, and how sharp the cut: above the letter's own shading (up to
# about 0.18), below a touching neighbour of another color (about 0.4)
SURE_INK = INK_DISTANCE + 0.1  # RGB distance from the table's color past which a pixel surely is ink
READ_JITTER = 1.5  # pixels: the reader learns from crops this far off each letter's centre, as far off as
# the finder's point may be
_READ = len(LETTERS) + len(COLORS) + ANGLE_BINS


def conv_block(c_in: int, c_out: int, stride: int = 1) -> nn.Sequential:
    # BatchNorm: without it the glyph reader sat at chance for its first hundreds of steps
    return nn.Sequential(nn.Conv2d(c_in, c_out, 4 if stride == 2 else 3, stride, 1, bias=False), nn.BatchNorm2d(c_out),
                         nn.LeakyReLU(0.2, inplace=True))


def coordinates(batch: int, size: int, device) -> torch.Tensor:
    """[batch, 2, size, size]: row and column, -1..1."""
    axis = torch.linspace(-1, 1, size, device=device)
    return torch.stack(torch.meshgrid(axis, axis, indexing="ij"))[None].expand(batch, -1, -1, -1)


class Trunk(nn.Module):
    """[B, 3, 64, 64] -> [B, 2w, 32, 32]: a U-Net down to 8x8, so every cell sees the whole board."""

    def __init__(self, w: int):
        super().__init__()
        self.stem = nn.Sequential(conv_block(5, w), conv_block(w, w))
        self.down1 = nn.Sequential(conv_block(w, 2 * w, 2), conv_block(2 * w, 2 * w))  # 32
        self.down2 = nn.Sequential(conv_block(2 * w, 4 * w, 2), conv_block(4 * w, 4 * w))  # 16
        self.down3 = nn.Sequential(conv_block(4 * w, 4 * w, 2), conv_block(4 * w, 4 * w))  # 8
        self.up2 = conv_block(8 * w, 4 * w)
        self.up1 = conv_block(6 * w, 2 * w)
        self.out_dim = 2 * w

    def forward(self, frame: torch.Tensor) -> torch.Tensor:
        position = coordinates(frame.shape[0], frame.shape[-1], frame.device)
        x = self.stem(channels_last(torch.cat([frame - 0.5, position], 1)))
        d1 = self.down1(x)
        d2 = self.down2(d1)
        d3 = self.down3(d2)
        u2 = self.up2(torch.cat([F.interpolate(d3, scale_factor=2.0), d2], 1))
        return self.up1(torch.cat([F.interpolate(u2, scale_factor=2.0), d1], 1))


class Reader(nn.Module):
    """[Q, 3, 16, 16] crops -> letter, color and angle-bin log-probabilities."""

    def __init__(self, w: int):
        super().__init__()
        self.net = nn.Sequential(conv_block(3, 2 * w), conv_block(2 * w, 2 * w), nn.MaxPool2d(2), conv_block(2 * w, 4 * w),
                                 conv_block(4 * w, 4 * w), nn.MaxPool2d(2), conv_block(4 * w, 4 * w), nn.Flatten(),
                                 nn.Linear(4 * w * 16, 128), nn.LeakyReLU(0.2, inplace=True), nn.Linear(128, _READ))

    def forward(self, crops: torch.Tensor) -> dict[str, torch.Tensor]:
        out = self.net(channels_last(crops - 0.5))
        letters = len(LETTERS) + len(COLORS)
        return {"letter": F.log_softmax(out[:, :len(LETTERS)], 1), "color": F.log_softmax(out[:, len(LETTERS):letters], 1),
                "angle": F.log_softmax(out[:, letters:], 1)}


def crop(frames: torch.Tensor, centres: torch.Tensor, turn: torch.Tensor) -> torch.Tensor:
    """frames [Q, C, 64, 64] -> [Q, C, CROP, CROP] around centres [Q, 2], the view turned by `turn`:
    a letter lying at angle a shows at a - turn."""
    return crops_at(frames, centres[:, None], -turn[:, None])


@cache
def letter_templates(font: str = SCENE_FONT, hidden: tuple[str, ...] = ()) -> torch.Tensor:
    """[26, CROP, CROP]: each letter upright in `font`, as `crop` shows a letter at its centre in a
    frame (alpha 0..1); empty for the `hidden` letters."""
    centre = MODEL_SIZE // 2
    low, high = centre - SPRITE // 2, centre + SPRITE // 2 + 1  # the sprite centred on pixel `centre`
    frames = torch.zeros(len(LETTERS), 1, MODEL_SIZE, MODEL_SIZE)
    for i, letter in enumerate(LETTERS):
        if letter not in hidden:
            frames[i, 0, low:high, low:high] = torch.from_numpy(sprite(letter, font, letter_pixels(MODEL_SIZE), 0.0))
    return crop(frames, torch.full((len(LETTERS), 2), float(centre)), torch.zeros(len(LETTERS)))[:, 0]


def template_fit(lifted: torch.Tensor, points: torch.Tensor, turn: torch.Tensor, templates: torch.Tensor) -> torch.Tensor:
    """[Q]: how well the mask `lifted` [Q, 1, H, W], viewed around `points` [Q, 2] turned by `turn` [Q],
    matches `templates` [Q, CROP, CROP] (soft IoU), at the best of TEMPLATE_SHIFTS."""
    fits = []
    for dy in TEMPLATE_SHIFTS:
        for dx in TEMPLATE_SHIFTS:
            view = crop(lifted, points + torch.tensor([dy, dx], device=points.device), turn)[:, 0]
            overlap = torch.minimum(view, templates).sum((1, 2))
            fits.append(overlap / torch.maximum(view, templates).sum((1, 2)).clamp(min=1e-6))
    return torch.stack(fits).amax(0)


def foreign_ink(frame: torch.Tensor, source: torch.Tensor, table: torch.Tensor) -> torch.Tensor:
    """[N, 1, H, W] logits against pixels of another letter's color: how far each pixel lies from
    every mix of the letter's own ink color (the median of the sure ink at its middle) and the
    table's color `table` [N, 3] at any shading (a + b with a, b >= 0 of the two), beyond
    FOREIGN_INK. A neighbour of another color lies off it, so a letter touching one is lifted
    alone (the color test alone took an L's blue neighbour with it, and left the L in pieces).
    Not the plane the two colors span: yellow lies on blue's and the table's. No sure ink at the
    middle: nothing against."""
    n, _, height, width = frame.shape
    unlike = color_distance(frame, table)
    sure = (disc(source, width, SEED) > 0.5) & (unlike > SURE_INK)
    ink = torch.where(sure, frame, torch.nan).flatten(2).nanmedian(2).values  # [N, 3]
    colors = torch.stack([ink, table], 2)  # [N, 3, 2]
    pixels = frame.flatten(2)  # [N, 3, P]
    gram = colors.transpose(1, 2) @ colors + 1e-6 * torch.eye(2, device=frame.device)
    weights = torch.linalg.solve(gram, colors.transpose(1, 2) @ pixels)  # [N, 2, P]: the nearest mix

    def along(color: torch.Tensor) -> torch.Tensor:  # the nearest point on one color's ray
        return color[:, :, None] * ((color[:, :, None] * pixels).sum(1, keepdim=True)
                                    / (color * color).sum(1)[:, None, None]).clamp(min=0)

    nearest = torch.where((weights >= 0).all(1, keepdim=True), colors @ weights,
                          torch.where(weights[:, :1] < 0, along(table), along(ink)))
    off = color_distance(pixels, nearest).view(n, 1, height, width)
    return torch.nan_to_num((off - FOREIGN_INK).clamp(min=0) / FOREIGN_SOFTNESS, nan=0.0)


def _bin_centres(device) -> torch.Tensor:
    return torch.arange(ANGLE_BINS, device=device) * (2 * math.pi / ANGLE_BINS) - math.pi


def angle_of(log_probs: torch.Tensor) -> torch.Tensor:
    """The reader's angle bins -> a reading direction: the likeliest bin, refined by the circular
    mean over it and its neighbours."""
    best = log_probs.argmax(1)
    around = (best[:, None] + torch.arange(-1, 2, device=best.device)) % ANGLE_BINS
    weights = log_probs.gather(1, around).exp()
    angles = _bin_centres(log_probs.device)[around]
    return torch.atan2((weights * angles.sin()).sum(1), (weights * angles.cos()).sum(1))


def angle_targets(angle: torch.Tensor) -> torch.Tensor:
    """[Q] angles -> [Q, ANGLE_BINS]: split between the two nearest bins."""
    position = torch.remainder(angle + math.pi, 2 * math.pi) / (2 * math.pi / ANGLE_BINS)
    low = position.floor().long() % ANGLE_BINS
    frac = position - position.floor()
    target = torch.zeros(len(angle), ANGLE_BINS, device=angle.device)
    target.scatter_add_(1, low[:, None], (1 - frac)[:, None])
    target.scatter_add_(1, ((low + 1) % ANGLE_BINS)[:, None], frac[:, None])
    return target


def feature_cell_centres(size: int, device) -> torch.Tensor:
    """[size * size, 2]: each cell's centre in pixel-index coordinates (row, col)."""
    axis = torch.arange(size, device=device, dtype=torch.float32) * CELL + (CELL - 1) / 2
    return torch.stack(torch.meshgrid(axis, axis, indexing="ij"), -1).view(-1, 2)


def soft_cell_target(points: torch.Tensor, size: int) -> torch.Tensor:
    """points [..., 2] (pixels) -> [..., size * size]: bilinear weights over the 4 nearest cells,
    so a finder trained on it can say where between cells a point lies."""
    grid = ((points - (CELL - 1) / 2) / CELL).clamp(0, size - 1 - 1e-4)
    low = grid.floor()
    frac = grid - low
    target = torch.zeros(*points.shape[:-1], size * size, device=points.device)
    for dr in (0, 1):
        for dc in (0, 1):
            weight = (frac[..., 0] if dr else 1 - frac[..., 0]) * (frac[..., 1] if dc else 1 - frac[..., 1])
            index = ((low[..., 0] + dr).clamp(max=size - 1) * size + (low[..., 1] + dc).clamp(max=size - 1)).long()
            target.scatter_add_(-1, index[..., None], weight[..., None])
    return target


def nearest_cell(points: torch.Tensor, size: int) -> torch.Tensor:
    cell = ((points - (CELL - 1) / 2) / CELL).round().clamp(0, size - 1).long()
    return cell[..., 0] * size + cell[..., 1]


def wrap(angle: torch.Tensor) -> torch.Tensor:
    return torch.remainder(angle + math.pi, 2 * math.pi) - math.pi
