"""Pictures of what fails, for the report's failure page (reports/failures.html).

Two folders, each of PNGs and an index (failures.json) that says what each picture shows, what the
readers read and why it failed:
- reports/lost_scenes/ (the `spell` stage): every test scene the imagination-checked loop (largest K)
  did not spell: the initial frame, pybullet's final frame of the plan it chose (blank when it chose
  none), and the imagined final boards of the plans it weighed (the chosen one first, up to four).
- reports/worst_boards/ (the `evaluate` stage): the test videos whose imagined final board the judge
  reads worst along the headline plan (fewest slots right, first sample): the true final frame beside
  the imagined one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from seepp.core.files import write_json
from seepp.core.grammar import board_word

FAILURES_INDEX = "failures.json"
WORST_BOARDS = 12  # how many of the worst-read imagined boards the page shows
SHOWN_PLANS = 4  # how many of a lost scene's weighed plans it shows
_GAP = 4  # white pixels between the frames of a picture


def board_text(board) -> str:
    """A board as "W.R.D" letters and their colors: `QUIZ (red, blue, -, green)`."""
    if board is None:
        return "none"
    return f"{board_word(list(board))} ({', '.join(obj.color if obj else '-' for obj in board)})"


def _row(frames: list[np.ndarray | None], size: int) -> np.ndarray:
    """Frames side by side, a blank where one is None."""
    tiles = [np.full((size, size, 3), 255, np.uint8) if f is None else f for f in frames]
    gap = np.full((size, _GAP, 3), 255, np.uint8)
    return np.concatenate([part for tile in tiles for part in (tile, gap)][:-1], axis=1)


def _write(entries: list[dict], pictures: list[list[np.ndarray | None]], out_dir: Path, about: dict) -> None:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in out_dir.glob("*.png"):  # DVC empties its outs; a direct call must not mix two runs' pictures
        stale.unlink()
    for entry, frames in zip(entries, pictures):
        size = next(f for f in frames if f is not None).shape[0]
        Image.fromarray(_row(frames, size)).save(out_dir / f"{entry['video_id']}.png", optimize=True)
    write_json(out_dir / FAILURES_INDEX, {**about, "entries": entries})


def write_lost_scenes(lost: list[dict], out_dir: Path, model: str, split: str, k: int) -> None:
    """`lost`: seepp.agent.evaluate's records of the scenes the loop did not spell, in test order."""
    entries = [{key: value for key, value in scene.items() if key not in ("initial", "imagined", "pybullet")}
               for scene in lost]
    pictures = [[scene["initial"], scene["pybullet"], *scene["imagined"]] for scene in lost]
    _write(entries, pictures, out_dir, {
        "model": model, "split": split, "k": k,
        "how": f"each test scene the imagination-checked loop (K = {k}) did not spell, with the OCR as its reader: "
               "the initial frame, pybullet's final frame of the chosen plan (blank: none chosen), then the imagined "
               "final board of each plan weighed, the chosen one first (what the OCR read of it beside)"})


def worst_boards(finals: list[dict | None], n: int = WORST_BOARDS) -> list[dict]:
    """The `n` final boards read with the fewest slots right (ties in test order), of those not all right."""
    wrong = [f for f in finals if f is not None and f["hits"] < f["slots"]]
    return sorted(wrong, key=lambda f: f["hits"] / max(f["slots"], 1))[:n]


def write_worst_boards(worst: list[dict], out_dir: Path, model: str, split: str, reader: str) -> None:
    entries = [{key: value for key, value in board.items() if key not in ("truth", "imagined")} for board in worst]
    _write(entries, [[board["truth"], board["imagined"]] for board in worst], out_dir, {
        "model": model, "split": split, "reader": reader,
        "how": f"the test videos whose imagined final board the {reader} reads worst along the headline plan "
               f"(slots right, letter & color, over every sample; the picture is the first sample): the true "
               "final frame, then the imagined one"})
