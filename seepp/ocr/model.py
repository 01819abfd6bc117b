"""The OCR network: one 64x64 frame -> the board's 4 slots and the scene's inventory.

Two parts, as a person would read the scene: find the letters, then read each one.
- The locator, a small convolutional net over the whole frame, draws for each board slot
  a 16x16 map (one cell per 4 pixels) of where that slot is (a distribution over the
  cells: the board's pose varies with the scene, so the reader finds it), and a 32x32 heat
  map (one cell per 2 pixels) of where any letter lies, on the board or off it. The heat
  map is the finer one because table letters can lie 5 px apart, centre to centre: at 4 px
  cells two such letters fell in neighbouring cells and gave one peak.
- The glyph reader sees a 16x16-pixel crop around one place and gives the paper's two
  classifiers: the character (26 letters or "empty") and the color (6 or "empty").
The board reading is the glyph reader on the crops at the 4 slots; the inventory is the
glyph reader on the crops at the heat map's peaks.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from seepp.core.errors import SeeppError
from seepp.core.grammar import COLORS, LETTERS, N_SLOTS, Obj
from seepp.core.paths import OCR_DIR
from seepp.data.frames import MODEL_SIZE
from seepp.nn.crops import crops_at, images_to_tensor
from seepp.nn.training import channels_last, load_checkpoint, load_weights, save_checkpoint
from seepp.sim.scene import SCENE_LETTERS

EMPTY_LETTER, EMPTY_COLOR = len(LETTERS), len(COLORS)  # the classes that mean "no letter here"
N_LETTER_CLASSES, N_COLOR_CLASSES = len(LETTERS) + 1, len(COLORS) + 1
OBJECTS = tuple(Obj(color, letter) for letter in LETTERS for color in COLORS)
CELL = 4  # pixels per cell of the locator's slot maps
CELLS = MODEL_SIZE // CELL
HEAT_CELL = 2  # pixels per cell of its letter heat map
HEAT_CELLS = MODEL_SIZE // HEAT_CELL
CHECKPOINT = "ocr.pt"


def _conv(c_in: int, c_out: int, stride: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True))


class Locator(nn.Module):
    def __init__(self, width: int):
        super().__init__()
        self.fine = nn.Sequential(_conv(3, width // 2, 2), _conv(width // 2, width, 1))  # 64 -> 32 px
        self.coarse = nn.Sequential(_conv(width, width, 2), _conv(width, width, 1), _conv(width, width, 1))  # -> 16
        self.slot_prior = nn.Parameter(torch.zeros(N_SLOTS, CELLS, CELLS))  # where slots usually are
        self.slots = nn.Conv2d(width, N_SLOTS, 3, padding=1)
        # the heat map sees the coarse features (what is a letter) beside the fine ones (exactly where)
        self.heat = nn.Sequential(_conv(2 * width, width // 4, 1), nn.Conv2d(width // 4, 1, 1))

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """slot maps [B, 4, 16, 16] (each a distribution over cells), letter heat logits [B, 32, 32]."""
        fine = self.fine(channels_last(images - 0.5))
        coarse = self.coarse(fine)
        slots = (self.slots(coarse) + self.slot_prior).flatten(2).softmax(-1).view(-1, N_SLOTS, CELLS, CELLS)
        heat = self.heat(torch.cat([fine, F.interpolate(coarse, scale_factor=2, mode="nearest")], 1))
        return slots, heat[:, 0]


class GlyphReader(nn.Module):
    def __init__(self, width: int, hidden: int):
        super().__init__()
        self.trunk = nn.Sequential(  # 16 -> 8 -> 4 px
            _conv(3, width, 1), _conv(width, 2 * width, 2), _conv(2 * width, 2 * width, 1),
            _conv(2 * width, 4 * width, 2), nn.Flatten(), nn.Linear(4 * width * 16, hidden), nn.ReLU(inplace=True))
        self.letter = nn.Linear(hidden, N_LETTER_CLASSES)  # the character classifier
        self.color = nn.Linear(hidden, N_COLOR_CLASSES)  # the color classifier

    def forward(self, crops: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        features = self.trunk(channels_last(crops - 0.5))
        return self.letter(features), self.color(features)


def cell_centres(cell: int = CELL) -> torch.Tensor:
    return torch.arange(MODEL_SIZE // cell, dtype=torch.float32) * cell + cell / 2 - 0.5  # pixel coordinates


def heat_cell(row: float, col: float) -> tuple[int, int]:
    """The heat map's cell holding a pixel position."""
    return tuple(min(max(int((p + 0.5) // HEAT_CELL), 0), HEAT_CELLS - 1) for p in (row, col))


def expected_position(slot_maps: torch.Tensor) -> torch.Tensor:
    """[B, 4, 16, 16] distributions -> [B, 4, 2] mean (row, column) in pixels."""
    centres = cell_centres().to(slot_maps.device)
    return torch.stack([(slot_maps.sum(3) * centres).sum(2), (slot_maps.sum(2) * centres).sum(2)], dim=-1)


def heat_peaks(heat_logits: torch.Tensor, threshold: float = 0.5, at_least: int = 0,
               floor: float = 0.05) -> list[torch.Tensor]:
    """Per frame, [P, 2] pixel positions of the heat map's local maxima above threshold, and
    below it the strongest others above `floor` until there are `at_least` (every scene holds
    SCENE_LETTERS letters: a letter lying half under the arm or another letter shows a weak
    peak, and was missing from the inventory). Each is refined by the heat-weighted mean of
    the 3x3 cells around it (two tied cells of one letter give one peak)."""
    heat = heat_logits.sigmoid()[:, None]
    is_peak = (heat == F.max_pool2d(heat, 3, 1, 1)) & (heat > floor)
    padded = F.pad(heat, (1, 1, 1, 1))[:, 0]
    centres = cell_centres(HEAT_CELL).to(heat.device)
    coords = torch.cat([centres[:1] - HEAT_CELL, centres, centres[-1:] + HEAT_CELL])  # of the padded map's cells
    peaks = []
    for b in range(heat.shape[0]):
        found = []
        cells = torch.nonzero(is_peak[b, 0]).tolist()
        for r, c in sorted(cells, key=lambda cell: -float(heat[b, 0, cell[0], cell[1]])):  # stable: ties row-major
            if heat[b, 0, r, c] <= threshold and len(found) >= at_least:
                break
            w = padded[b, r:r + 3, c:c + 3]
            peak = torch.stack([(w.sum(1) * coords[r:r + 3]).sum(), (w.sum(0) * coords[c:c + 3]).sum()]) / w.sum()
            if all((peak - other).abs().max() >= HEAT_CELL for other in found):
                found.append(peak)
        peaks.append(torch.stack(found) if found else torch.zeros(0, 2))
    return peaks


class OcrNet(nn.Module):
    def __init__(self, locator_width: int = 48, glyph_width: int = 24, hidden: int = 128):
        super().__init__()
        self.config = {"locator_width": locator_width, "glyph_width": glyph_width, "hidden": hidden}
        self.locator = Locator(locator_width)
        self.glyphs = GlyphReader(glyph_width, hidden)


@dataclass(frozen=True)
class Reading:
    """What the OCR read in one frame."""

    board: tuple[Obj | None, ...]  # left to right; None: empty slot
    inventory: tuple[Obj, ...]  # sorted
    slot_confidence: tuple[float, ...]  # probability of the letter read (or of "empty")

    @property
    def word(self) -> str:
        """The board as text, "." for an empty slot."""
        return "".join(obj.letter if obj else "." for obj in self.board)

    def to_json(self) -> dict:
        return {"board": [None if o is None else {"letter": o.letter, "color": o.color} for o in self.board],
                "word": self.word, "slot_confidence": [round(c, 4) for c in self.slot_confidence],
                "inventory": [{"letter": o.letter, "color": o.color} for o in self.inventory]}


def _objects(letter_logits: torch.Tensor, color_logits: torch.Tensor) -> tuple[list[Obj | None], list[float]]:
    """A crop is empty when the character classifier says so; otherwise its color is the
    color classifier's best among the 6 (so a letter read always has a color)."""
    confidence, letters = letter_logits.softmax(-1).max(-1)
    colors = color_logits[:, :EMPTY_COLOR].argmax(-1)
    objects = [None if int(letter) == EMPTY_LETTER else Obj(COLORS[int(color)], LETTERS[int(letter)])
               for letter, color in zip(letters, colors)]
    return objects, confidence.tolist()


@torch.no_grad()
def read(net: OcrNet, images: torch.Tensor) -> list[Reading]:
    """images [B, 3, 64, 64] in [0, 1] -> one Reading per frame."""
    slot_maps, heat = net.locator(images)
    peaks = heat_peaks(heat, at_least=SCENE_LETTERS)
    # the slots' crops and every frame's letters' crops, read in one call
    crops = torch.cat([crops_at(images, expected_position(slot_maps))]
                      + [crops_at(images[b:b + 1], found[None]) for b, found in enumerate(peaks) if len(found)])
    objects, confidence = _objects(*net.glyphs(crops))
    board, letters = objects[:len(images) * N_SLOTS], iter(objects[len(images) * N_SLOTS:])
    readings = []
    for b, found in enumerate(peaks):
        inventory = [next(letters) for _ in range(len(found))]
        readings.append(Reading(tuple(board[b * N_SLOTS:(b + 1) * N_SLOTS]), tuple(sorted({o for o in inventory if o})),
                                tuple(confidence[b * N_SLOTS:(b + 1) * N_SLOTS])))
    return readings


def save(net: OcrNet, model_dir: Path, extra: dict) -> Path:
    model_dir.mkdir(parents=True, exist_ok=True)
    path = model_dir / CHECKPOINT
    save_checkpoint({"config": net.config, "state_dict": net.state_dict(), **extra}, path)
    return path


class OcrReader:
    """A trained reader, the OCR (models/ocr/) or the judge (models/judge/): weights only, no pickled code runs."""

    def __init__(self, model_dir: Path = OCR_DIR, stage: str = "ocr"):
        """`stage`: the DVC stage that trains it (ocr, or judge for the independent judge)."""
        path = Path(model_dir) / CHECKPOINT
        if not path.is_file():
            raise SeeppError(f"no {'OCR' if stage == 'ocr' else stage} at {path}: train it with `dvc repro {stage}`")
        fix = f"retrain it with `dvc repro {stage}`"
        checkpoint = load_checkpoint(path, fix, ("config", "state_dict"))
        try:
            self.net = OcrNet(**checkpoint["config"])
        except (TypeError, ValueError) as error:
            raise SeeppError(f"{path} holds an unknown OCR config ({error}): {fix}") from None
        load_weights(self.net, checkpoint["state_dict"], path, fix)
        self.net.eval()

    def read_tensor(self, images: torch.Tensor, batch_size: int = 256) -> list[Reading]:
        return [r for i in range(0, len(images), batch_size) for r in read(self.net, images[i:i + batch_size])]

    def read(self, frames: np.ndarray) -> list[Reading]:
        """frames: [n, 64, 64, 3] uint8 (seepp.data.frames)."""
        return self.read_tensor(images_to_tensor(frames))
