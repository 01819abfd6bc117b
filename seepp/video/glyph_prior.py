"""ecsm_copy's visual prior on letter shapes: font renders of all 26 letters pasted into frames.

On the unseen split no training scene shows F, J, Q or X, yet at test time the model must
find "the purple F" on the table. Scenes cannot teach that; fonts can. Each training batch
gets a few extra letters pasted onto the table: rendered with PIL in the fonts the glyph
CLIP pretrains on (matplotlib's, the scene's DejaVu Sans Bold among them), any letter,
any of the scene colors, at any angle, at the scene's letter size. The same letter sits at
the same place in every keyframe of the video, so it is scenery the pixel loss agrees
with, and a labelled distractor for the letter finder, which so learns every letter's
shape, including those the split hides.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from PIL import Image, ImageDraw, ImageFont

from seepp.core.grammar import COLORS, LETTERS
from seepp.core.palette import RGB
from seepp.sim.camera import object_pixels
from seepp.sim.geometry import LETTER_HEIGHT
from seepp.text.glyph_clip import FONT_DIR, TRAIN_FONTS

SCENE_FONT = "DejaVuSans-Bold.ttf"  # the font seepp/sim/glyphs.py extrudes the scene's letters from
SCENE_TYPEFACE = ("DejaVuSans.ttf", SCENE_FONT, "DejaVuSans-Oblique.ttf")  # its faces (DejaVu Sans Mono is its own design)
# video.copy.prior_fonts: the fonts the prior pastes, and the one the angle templates are drawn in
PRIOR_FONTS = {"all": TRAIN_FONTS, "other": tuple(font for font in TRAIN_FONTS if font not in SCENE_TYPEFACE)}
TEMPLATE_FONT = {"all": SCENE_FONT, "other": "DejaVuSansMono-Bold.ttf"}  # "other": the closest bold sans left
SPRITE = 17  # pixels (64 px frames): room for a W at any angle
ANGLES = 24
CLEARANCE = 10.0  # pixels between a pasted letter's centre and any other letter's
_SCALE = 4  # sprites are drawn this much larger, then shrunk: anti-aliased like the renderer's


def letter_pixels(image_size: int = 64) -> float:
    """A letter's cap height in pixels, as the camera shows it."""
    ends = object_pixels([{"x": 0.6, "y": 0.0}, {"x": 0.6 + LETTER_HEIGHT, "y": 0.0}], image_size)
    return float(np.linalg.norm(ends[1] - ends[0]))


def sprite(letter: str, font_file: str, cap: float, angle: float) -> np.ndarray:
    """Alpha [SPRITE, SPRITE] in 0..1: the letter centred on its bounding box, cap height
    `cap` pixels, its reading direction at `angle` (atan2(d_row, d_col)) in the image."""
    big = SPRITE * _SCALE
    probe = ImageFont.truetype(str(FONT_DIR / font_file), 100)
    cap_box = ImageDraw.Draw(Image.new("L", (1, 1))).textbbox((0, 0), "H", font=probe)
    font = ImageFont.truetype(str(FONT_DIR / font_file), max(4, round(100 * cap * _SCALE / (cap_box[3] - cap_box[1]))))
    layer = Image.new("L", (big, big), 0)
    draw = ImageDraw.Draw(layer)
    left, top, right, bottom = draw.textbbox((0, 0), letter, font=font)
    draw.text(((big - (right - left)) / 2 - left, (big - (bottom - top)) / 2 - top), letter, fill=255, font=font)
    # PIL turns counter-clockwise as seen, rows down: a reading direction at -degrees
    layer = layer.rotate(-math.degrees(angle), resample=Image.BILINEAR)
    return np.asarray(layer.resize((SPRITE, SPRITE), Image.BOX), dtype=np.float32) / 255.0


class GlyphPaster:
    """Sprites [letters, fonts, ANGLES, SPRITE, SPRITE], rendered once, pasted into batches: every letter but
    `hidden` (video.copy.hidden_letters), in `fonts`."""

    def __init__(self, image_size: int = 64, fonts: tuple[str, ...] = TRAIN_FONTS, hidden: tuple[str, ...] = ()):
        self.image_size = image_size
        cap = letter_pixels(image_size)
        self.angles = torch.arange(ANGLES) * (2 * math.pi / ANGLES) - math.pi
        shown = [letter for letter in LETTERS if letter not in hidden]
        self.letters = torch.tensor([LETTERS.index(letter) for letter in shown])  # a sprite's letter in LETTERS
        self.sprites = torch.from_numpy(np.stack([[[sprite(letter, font, cap, float(a)) for a in self.angles]
                                                   for font in fonts] for letter in shown]))
        self.colors = torch.tensor([RGB[c] for c in COLORS])

    def paste(self, frames: torch.Tensor, objects: torch.Tensor, slots: torch.Tensor, n: int,
              generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """frames [B, T, 3, H, W] in 0..1, their letters objects [B, T, m, 5] and board slots [B, 4, 2]
        -> (frames with n letters pasted on the table, objects [B, T, m + n, 5]; letter and color
        -1 where no free place was found)."""
        batch, steps = frames.shape[:2]
        frames, extra = frames.clone(), torch.zeros(batch, steps, n, 5)
        extra[..., 3:] = -1  # no letter: a paste that found no free place
        half, size = SPRITE // 2, self.image_size
        for b in range(batch):
            taken = torch.cat([objects[b, :, :, :2].reshape(-1, 2), slots[b]])
            top = float(slots[b, :, 0].max()) + SPRITE / 2  # the table below the board, where letters lie
            for p in range(n):
                candidates = torch.rand(64, 2, generator=generator) * (size - 2 * half - 2) + half + 1
                candidates[:, 0] = top + torch.rand(64, generator=generator) * (size - half - 1 - top)
                # clear of every letter (wherever it is in the video) and of the board's slots
                clear = torch.cdist(candidates, taken).min(1).values > CLEARANCE
                if not clear.any():
                    continue
                row, col = candidates[clear.nonzero()[0, 0]].round()
                drawn, font, angle, color = (int(torch.randint(k, (1,), generator=generator))
                                             for k in (len(self.letters), self.sprites.shape[1], ANGLES, len(COLORS)))
                shade = 0.8 + 0.3 * torch.rand(1, generator=generator)
                alpha, letter = self.sprites[drawn, font, angle], int(self.letters[drawn])
                r0, c0 = int(row) - half, int(col) - half
                patch = frames[b, :, :, r0:r0 + SPRITE, c0:c0 + SPRITE]
                ink = (self.colors[color] * shade).clamp(0, 1)[None, :, None, None]
                frames[b, :, :, r0:r0 + SPRITE, c0:c0 + SPRITE] = patch * (1 - alpha) + ink * alpha
                extra[b, :, p] = torch.tensor([row, col, float(self.angles[angle]), letter, color])
                taken = torch.cat([taken, torch.stack([row, col])[None]])
        return frames, torch.cat([objects, extra], 2)
