"""reports/failures.html: this workspace's failures, pictured: every test scene the loop did not spell and
the imagined final boards the judge reads worst (seepp.evaluation.failures writes the pictures), each with
what was read and why it failed. Nothing is loaded but the PNGs beside it."""

from __future__ import annotations

import html
import json
import os
from pathlib import Path

from seepp.core.paths import LOST_SCENES_DIR, WORST_BOARDS_DIR
from seepp.evaluation.failures import FAILURES_INDEX
from seepp.report.gallery import board_text

STYLE = ("body{font-family:sans-serif;margin:2em;max-width:90em}figure{margin:1em 0}img{height:8em;"
         "image-rendering:pixelated}figcaption{font-size:.85em;max-width:60em}dt{font-weight:bold}"
         "dd{margin:0 0 .2em 1em}")


def _index(root: Path, folder: Path) -> dict | None:
    try:
        return json.loads((root / folder / FAILURES_INDEX).read_text())
    except (OSError, ValueError):
        return None


def _figure(page: Path, root: Path, folder: Path, entry: dict, caption: list[tuple[str, str]]) -> str:
    image = Path(os.path.relpath(root / folder / f"{entry['video_id']}.png", page.parent)).as_posix()
    rows = "".join(f"<dt>{html.escape(name)}</dt><dd>{html.escape(value)}</dd>" for name, value in caption)
    return (f'<figure id="{html.escape(entry["video_id"])}"><img src="{html.escape(image)}" alt="{html.escape(entry["word"])}">'
            f"<figcaption><dl>{rows}</dl></figcaption></figure>")


def _lost(page: Path, root: Path, index: dict) -> str:
    figures = [_figure(page, root, LOST_SCENES_DIR, e, [
        ("scene", f"{e['video_id']}: spell {e['word']} (replay: seepp spell \"Spell the word {e['word']}\" --scene "
                  f"{e['video_id']} --sample-seed {e['sample_seed']} --k {index['k']})"),
        ("why", e["why"]),
        ("the OCR listed", ", ".join(e["seen"])), ("the scene holds", ", ".join(e["objects"])),
        *[(f"plan {i + 1}{' (chosen)' if e['accepted'] and i == 0 else ''}", f"{plan}; imagined board read: {read}")
          for i, (plan, read) in enumerate(zip(e["plans"], e["imagined_read"]))]]) for e in index["entries"]]
    return (f"<h2>Lost loop scenes: {len(figures)}</h2><p>{html.escape(index['how'])} ({html.escape(index['model'])}, "
            f"{html.escape(index['split'])} split).</p>" + ("".join(figures) or "<p>none: every test scene spelled</p>"))


def _worst(page: Path, root: Path, index: dict) -> str:
    figures = [_figure(page, root, WORST_BOARDS_DIR, e, [
        ("video", f"{e['video_id']}: {e['task']}"), ("plan", " ".join(e["plan"] or ["none (no usable plan)"])),
        (f"the {index['reader']} read", board_text(e["read"]) if e["read"] else "nothing imagined"),
        ("slots right", f"{e['hits']} of {e['slots']} (letter & color, every sample)")]) for e in index["entries"]]
    return (f"<h2>Worst imagined boards: {len(figures)}</h2><p>{html.escape(index['how'])} "
            f"({html.escape(index['model'])}, {html.escape(index['split'])} split).</p>"
            + ("".join(figures) or "<p>none: every imagined final board read right</p>"))


def failures_html(root: Path, page: Path) -> str:
    """The page, from the indexes the spell and evaluate stages wrote under `root` (a section says so where
    its stage has not run)."""
    parts = []
    for folder, section, stage in ((LOST_SCENES_DIR, _lost, "spell"), (WORST_BOARDS_DIR, _worst, "evaluate")):
        index = _index(root, folder)
        parts.append(section(page, root, index) if index else f"<p>no {folder}: run `dvc repro {stage}`</p>")
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>See-PP failures</title><style>{STYLE}</style>"
            f"</head><body><h1>What fails</h1>{''.join(parts)}</body></html>")
