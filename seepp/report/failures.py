"""reports/failures.html: this workspace's failures, pictured: every test scene the loop did not spell and
the imagined final boards the judge reads worst (seepp.evaluation.failures writes the pictures), each with
what was read and why it failed. Nothing is loaded but the PNGs beside it."""

from __future__ import annotations

import html
from pathlib import Path

from seepp.core.paths import LOST_SCENES_DIR, WORST_BOARDS_DIR
from seepp.report.failure_figures import STYLE, figure, lost_figures, read_index
from seepp.report.gallery import board_text


def _lost(page: Path, root: Path, index: dict) -> str:
    figures = lost_figures(page, root / LOST_SCENES_DIR, index)
    return (f"<h2>Lost loop scenes: {len(figures)}</h2><p>{html.escape(index['how'])} ({html.escape(index['model'])}, "
            f"{html.escape(index['split'])} split).</p>" + ("".join(figures) or "<p>none: every test scene spelled</p>"))


def _worst(page: Path, root: Path, index: dict) -> str:
    figures = [figure(page, root / WORST_BOARDS_DIR, e, [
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
        index = read_index(root / folder)
        parts.append(section(page, root, index) if index else f"<p>no {folder}: run `dvc repro {stage}`</p>")
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>See-PP failures</title><style>{STYLE}</style>"
            f"</head><body><h1>What fails</h1>{''.join(parts)}<p>Off the training distribution: the robustness "
            "suite's page, <a href='robustness/index.html'>robustness/index.html</a> (`dvc repro robustness/dvc.yaml` "
            "writes it).</p></body></html>")
