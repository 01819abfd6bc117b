"""reports/gallery.html: every showcase task with its plan, the ground truth and every run's imagined keyframes."""

from __future__ import annotations

import html
import os
from pathlib import Path

from seepp.core.paths import GALLERY_IMAGES, SHOWCASE_DIR
from seepp.report.figures import run_label
from seepp.report.runs import Run, distinct_runs

GALLERY_ROWS = ("ground truth", "along the true plan", "along its planner's plan")  # a showcase PNG's rows, top down


def _board_text(reading: dict) -> str:
    """An OCR reading's board as `red M, blue A, -, green E` (`-`: read empty)."""
    return ", ".join("-" if slot is None else f"{slot['color']} {slot['letter']}" for slot in reading["board"])


def gallery_html(runs: list[Run], page: Path, trained: dict[str, frozenset[str]] | None = None) -> str:
    """A static page: each showcase task with its plan, the ground truth and every run's imagined
    keyframes. Images are the runs' own showcase PNGs where they lie on disk; an experiment only in
    git has its PNGs written beside the page (gallery/NAME/)."""
    distinct = [run for run in distinct_runs(runs) if run.showcase]
    videos = {v["video_id"]: v for run in distinct for v in run.showcase["videos"]}
    parts = ["<!doctype html>", '<html lang="en"><head><meta charset="utf-8"><title>See-PP gallery</title>',
             "<style>body{font-family:sans-serif;margin:2em;max-width:90em}figure{display:inline-block;margin:.5em;"
             "vertical-align:top;width:27em}.frames{display:flex;gap:.3em}.frames img{width:22em;"
             "image-rendering:pixelated}.rows{display:flex;flex-direction:column;width:4.7em;font-size:.75em;"
             "text-align:right}.rows span{flex:1;display:flex;align-items:center;justify-content:flex-end}"
             "figcaption{font-size:.85em}ol{margin:.2em 0 .2em 1.2em;padding:0}</style></head><body>",
             "<h1>See-PP: imagined test tasks</h1>",
             "<p>Every run imagines the same showcase videos, whatever split it was trained on. Each image: the 5 "
             "keyframes in three rows: the ground truth, the model along the ground-truth plan, the model along "
             "its planner's plan (models without a plan: the same frames). Written by the <code>report</code> "
             "stage.</p>"]
    if not videos:
        parts.append("<p>No evaluated run has a showcase yet: <code>dvc repro evaluate</code>.</p>")
    for video_id, video in sorted(videos.items(), key=lambda item: (item[1]["test_of"], item[0])):
        parts.append(f"<section><h2>{html.escape(video['task'])} <small>({video_id}, a test video of the "
                     f"{video['test_of']} split)</small></h2><p>Ground-truth plan:</p><ol>"
                     + "".join(f"<li>{html.escape(step)}</li>" for step in video["truth_plan"]) + "</ol>")
        for run in distinct:
            entry = next((v for v in run.showcase["videos"] if v["video_id"] == video_id), None)
            if entry is None:
                continue
            source = f"{SHOWCASE_DIR}/{video_id}.png"
            if run.folder is not None:
                image = Path(os.path.relpath(run.folder / source, page.parent))
            else:
                image = Path(GALLERY_IMAGES) / run.name / f"{video_id}.png"
                (page.parent / image).parent.mkdir(parents=True, exist_ok=True)
                (page.parent / image).write_bytes(run.read(source))
            plan = entry["planner_plan"]
            caption = "planner's plan: " + ("<ol>" + "".join(f"<li>{html.escape(s)}</li>" for s in plan) + "</ol>"
                                            if plan else "none")
            label = html.escape(run_label(run, video_id, trained))
            read = entry.get("final_board_read")  # absent in showcases written before the OCR's reading was kept
            if read:
                caption += ("<br>the OCR reads the final board: " + "; ".join(
                    f"{html.escape(name)}: <code>{html.escape(_board_text(read[key]))}</code>"
                    for name, key in zip(GALLERY_ROWS, read)))
            rows = "".join(f"<span>{name}</span>" for name in GALLERY_ROWS)
            parts.append(f'<figure><div class="frames"><div class="rows">{rows}</div>'
                         f'<img src="{image.as_posix()}" alt="{label}"></div>'
                         f"<figcaption><b>{label}</b>, run {html.escape(run.name)}<br>"
                         f"{caption}</figcaption></figure>")
        parts.append("</section>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
