"""reports/gallery.html: every showcase task with its plan, its ground truth once, and every run's imagined
keyframes with the run's numbers; a table of contents, and filters by model and split (plain JavaScript in
the page: nothing is loaded when it is opened)."""

from __future__ import annotations

import html
import os
from pathlib import Path

from seepp.core.paths import GALLERY_IMAGES, SHOWCASE_DIR
from seepp.report.figures import run_label
from seepp.report.runs import NAMES, Run, distinct_runs, headline

GALLERY_ROWS = ("ground truth", "along the true plan", "along its planner's plan")  # a showcase PNG's rows, top down
STYLE = ("[hidden]{display:none!important}body{font-family:sans-serif;margin:2em;max-width:90em}figure{display:inline-block;margin:.5em;"
         "vertical-align:top;width:27em}.frames{display:flex;gap:.3em}.frames img{width:22em;object-fit:cover;"
         "image-rendering:pixelated}img.truth{aspect-ratio:5/1;object-position:50% 0}img.imagined{aspect-ratio:5/2;"
         "object-position:50% 100%}.rows{display:flex;flex-direction:column;width:4.7em;font-size:.75em;"
         "text-align:right}.rows span{flex:1;display:flex;align-items:center;justify-content:flex-end}"
         "figcaption{font-size:.85em}.numbers{color:#333}ol{margin:.2em 0 .2em 1.2em;padding:0}"
         "nav{margin:1em 0}nav label{margin-right:1em}.toc li{display:inline-block;margin-right:1.5em}")
# Each figure carries its run's model and split; a box unticked hides every figure of its value.
SCRIPT = """<script>
const boxes = Array.from(document.querySelectorAll('nav.filters input'));
function apply() {
  const on = {model: new Set(), split: new Set()};
  for (const box of boxes) if (box.checked) on[box.name].add(box.value);
  for (const figure of document.querySelectorAll('figure.run'))
    figure.hidden = !(on.model.has(figure.dataset.model) && on.split.has(figure.dataset.split));
}
for (const box of boxes) box.addEventListener('change', apply);
</script>"""


def board_text(reading: dict) -> str:
    """An OCR reading's board as `red M, blue A, -, green E` (`-`: read empty)."""
    return ", ".join("-" if slot is None else f"{slot['color']} {slot['letter']}" for slot in reading["board"])


def _image(run: Run, video_id: str, page: Path) -> str:
    """Where the page finds the run's showcase PNG: on disk where the run lies there, else written beside the
    page (an experiment only in git: gallery/NAME/)."""
    source = f"{SHOWCASE_DIR}/{video_id}.png"
    if run.folder is not None:
        return Path(os.path.relpath(run.folder / source, page.parent)).as_posix()
    image = Path(GALLERY_IMAGES) / run.name / f"{video_id}.png"
    (page.parent / image).parent.mkdir(parents=True, exist_ok=True)
    (page.parent / image).write_bytes(run.read(source))
    return image.as_posix()


def _numbers(run: Run) -> str:
    """The run's own numbers over all its test videos, as `seepp exps` prints them."""
    row = headline(run)
    parts = [("judge L&amp;C", row["judge_both"], "%"), ("OCR L&amp;C", row["ocr_both"], "%"), ("SSIM", row["ssim"], ""),
             ("spelled", row["spelled_imagination_checked"], "%")]
    shown = [f"{name} {value:.4g}{unit}" for name, value, unit in parts if value is not None]
    return " · ".join((["judge: not re-judged"] if row["judge_both"] is None else []) + shown)


def _card(run: Run, entry: dict, page: Path, trained) -> str:
    video_id, plan = entry["video_id"], entry["planner_plan"]
    label = html.escape(run_label(run, video_id, trained))
    caption = "planner's plan: " + ("<ol>" + "".join(f"<li>{html.escape(s)}</li>" for s in plan) + "</ol>"
                                    if plan else "none")
    read = entry.get("final_board_read")  # absent in showcases written before the OCR's reading was kept
    if read:  # its ground truth's reading is the task's, shown once above
        caption += ("<br>the OCR reads the final board: " + "; ".join(
            f"{html.escape(name)}: <code>{html.escape(board_text(read[key]))}</code>"
            for name, key in list(zip(GALLERY_ROWS, read))[1:]))
    rows = "".join(f"<span>{name}</span>" for name in GALLERY_ROWS[1:])
    model, split, _ = run.key
    return (f'<figure class="run" data-model="{html.escape(model)}" data-split="{html.escape(split)}">'
            f'<div class="frames"><div class="rows">{rows}</div><img class="imagined" src="{_image(run, video_id, page)}"'
            f' alt="{label}"></div><figcaption><b>{label}</b>, run {html.escape(run.name)}<br>'
            f'<span class="numbers">{_numbers(run)}</span><br>{caption}</figcaption></figure>')


def _filters(runs: list[Run]) -> str:
    models = dict.fromkeys(run.key[0] for run in runs)
    splits = dict.fromkeys(run.key[1] for run in runs)
    boxes = [f'<label><input type="checkbox" name="{name}" value="{html.escape(value)}" checked> {html.escape(shown)}'
             "</label>" for name, values in (("model", {m: NAMES.get(m, m) for m in models}),
                                             ("split", {s: f"trained on the {s} split" for s in splits}))
             for value, shown in values.items()]
    return '<nav class="filters"><b>Show:</b> ' + " ".join(boxes) + "</nav>"


def gallery_html(runs: list[Run], page: Path, trained: dict[str, frozenset[str]] | None = None) -> str:
    """A static page: each showcase task with its plan, its ground truth (once) and every run's imagined
    keyframes beside the run's numbers."""
    distinct = [run for run in distinct_runs(runs) if run.showcase]
    videos = {v["video_id"]: v for run in distinct for v in run.showcase["videos"]}
    ordered = sorted(videos.items(), key=lambda item: (item[1]["test_of"], item[0]))
    parts = ["<!doctype html>", '<html lang="en"><head><meta charset="utf-8"><title>See-PP gallery</title>',
             f"<style>{STYLE}</style></head><body>", "<h1>See-PP: imagined test tasks</h1>",
             "<p>Every run imagines the same showcase videos, whatever split it was trained on. Each task: its "
             "ground-truth keyframes once, then each run's 4 imagined keyframes after the initial frame in two rows: "
             "along the ground-truth plan and along its planner's plan (models without a plan: the same frames), "
             "with the run's numbers over all its test videos (letter &amp; color of the final board by the judge "
             "and the OCR, SSIM, spelled in pybullet). Written by the <code>report</code> stage.</p>"]
    if not videos:
        parts.append("<p>No evaluated run has a showcase yet: <code>dvc repro evaluate</code>.</p>")
    else:
        parts += [_filters(distinct), '<nav class="toc"><b>Tasks:</b><ul>' + "".join(
            f'<li><a href="#{video_id}">{html.escape(video["task"])}</a> ({video["test_of"]} test)</li>'
            for video_id, video in ordered) + "</ul></nav>"]
    for video_id, video in ordered:
        cards = [_card(run, entry, page, trained) for run in distinct
                 for entry in run.showcase["videos"] if entry["video_id"] == video_id]
        first = next(run for run in distinct if any(v["video_id"] == video_id for v in run.showcase["videos"]))
        read = next(v for v in first.showcase["videos"] if v["video_id"] == video_id).get("final_board_read")
        truth_read = (f"<p>the OCR reads its final board: <code>{html.escape(board_text(next(iter(read.values()))))}"
                      "</code></p>" if read else "")
        parts.append(f'<section id="{video_id}"><h2>{html.escape(video["task"])} <small>({video_id}, a test video '
                     f"of the {video['test_of']} split)</small></h2><p>Ground-truth plan:</p><ol>"
                     + "".join(f"<li>{html.escape(step)}</li>" for step in video["truth_plan"]) + "</ol>"
                     f'<div class="frames"><div class="rows"><span>{GALLERY_ROWS[0]}</span></div><img class="truth" '
                     f'src="{_image(first, video_id, page)}" alt="ground truth of {video_id}"></div>{truth_read}'
                     + "".join(cards) + "</section>")
    parts += [SCRIPT, "</body></html>"]
    return "\n".join(parts) + "\n"
