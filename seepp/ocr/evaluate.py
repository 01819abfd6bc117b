"""How well the OCR reads: per-slot accuracy, empty slots, the inventory, and under blur."""

from __future__ import annotations

import numpy as np

from seepp.core.grammar import SLOTS, Obj
from seepp.core.numbers import percent
from seepp.data.keyframes import FrameSet
from seepp.nn.crops import images_to_tensor
from seepp.ocr.augment import gaussian_blur
from seepp.ocr.model import OcrReader, Reading


def _truth(board: list[dict]) -> list[Obj | None]:
    return [None if cell["letter"] is None else Obj(cell["color"], cell["letter"]) for cell in board]


def board_scores(readings: list[Reading], boards: list[list[dict]]) -> dict:
    """Slot-level accuracy (an empty slot is right when read empty): letter, color and
    both, over all slots, per slot, on empty slots and on occupied ones."""
    rows = []  # (slot, occupied, letter ok, color ok)
    for reading, board in zip(readings, boards):
        for slot, (read, true) in enumerate(zip(reading.board, _truth(board))):
            rows.append((slot, true is not None,
                         (read and read.letter) == (true and true.letter), (read and read.color) == (true and true.color)))
    rows = np.array(rows, dtype=int).reshape(-1, 4)

    def scores(selected):
        letter, color = selected[:, 2], selected[:, 3]
        return {"slots": len(selected), "letter": percent(letter.sum(), len(selected)),
                "color": percent(color.sum(), len(selected)), "both": percent((letter & color).sum(), len(selected))}

    return {"all_slots": scores(rows),
            "per_slot": {name.replace(" ", "_"): scores(rows[rows[:, 0] == k]) for k, name in enumerate(SLOTS)},
            "occupied_slots": scores(rows[rows[:, 1] == 1]),
            "empty_slots_read_empty": percent((rows[rows[:, 1] == 0][:, 2]).sum(), int((rows[:, 1] == 0).sum()))}


def inventory_scores(readings: list[Reading], scenes: list[list[Obj]]) -> dict:
    """Exact match (the frame's whole set right) and micro-averaged F1 over the 156 objects."""
    exact = true_pos = n_read = n_true = 0
    for reading, scene in zip(readings, scenes):
        read, true = set(reading.inventory), set(scene)
        exact += read == true
        true_pos += len(read & true)
        n_read += len(read)
        n_true += len(true)
    precision, recall = true_pos / max(1, n_read), true_pos / max(1, n_true)
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return {"frames": len(readings), "exact_match": percent(exact, len(readings)),
            "precision": round(100 * precision, 2), "recall": round(100 * recall, 2), "f1": round(100 * f1, 2)}


def evaluate(reader: OcrReader, data: FrameSet, blur_sigmas: tuple[float, ...]) -> tuple[dict, list[dict]]:
    """metrics (clean frames, and each blur) and the blur curve's rows for `dvc plots`."""
    images = images_to_tensor(data.images)
    metrics, curve = {}, []
    for sigma in (0.0, *blur_sigmas):
        seen = images if sigma == 0 else gaussian_blur(images, sigma)
        readings = reader.read_tensor(seen)
        board, inventory = board_scores(readings, data.boards), inventory_scores(readings, data.scenes)
        summary = {key: board["all_slots"][key] for key in ("letter", "color", "both")}
        summary |= {"occupied_both": board["occupied_slots"]["both"], "inventory_f1": inventory["f1"]}
        if sigma == 0:
            metrics["clean"] = {"board": board, "inventory": inventory}
        else:
            metrics.setdefault("blur", {})[f"sigma_{sigma:g}"] = summary
        curve.append({"sigma": sigma, **summary})
    return metrics, curve

