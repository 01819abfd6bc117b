"""The report stage: metrics/tables.md (the paper's tables, See-PP's runs beside the paper's rows), the
paper's Figs. 3, 4 and 5 and reports/gallery.html, from every evaluated run (seepp.report.runs).

A run is one evaluated (model, split, mode): its metrics/video.json, and the showcase its
evaluate stage imagined. Runs come from the workspace, from every DVC experiment (so
`dvc exp run -S model=csm` adds a row) and from the runs `seepp ablate` saved.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from seepp.core.paths import (FAILURES_PAGE, GALLERY, GALLERY_IMAGES, KEYFRAME_FIGURE, QUALITATIVE_FIGURE,
                              SEEN_UNSEEN_FIGURE)
from seepp.report.figures import QUALITATIVE, SEEN_UNSEEN, keyframe_figure, showcase_figure, training_videos
from seepp.report.failures import failures_html
from seepp.report.gallery import gallery_html
from seepp.report.runs import Run, distinct_runs, file_reader, gather_runs, read_json
from seepp.report.seeds_table import seeds_table
from seepp.report.tables import tables_markdown


def write_report(root, out, figures_dir) -> list[Run]:
    """metrics/tables.md, the figures and the gallery from every evaluated run, and this workspace's failure
    page; returns the runs it found."""
    every = gather_runs(root)
    runs = [run for run in every if run.draw is None]  # the tables' rows: the pipeline seed's runs
    plain = [run for run in runs if run.variant is None]  # the figures' and the gallery's: a model as it is
    planners = [planner for planner in (run.json("metrics/planner.json") for run in distinct_runs(runs)) if planner]
    workspace = read_json(file_reader(Path(root)), "metrics/planner.json")
    if workspace:
        planners.insert(0, workspace)
    Path(out).write_text(tables_markdown(runs, planners, seeds_table(every)))
    figures_dir = Path(figures_dir)
    figures_dir.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(figures_dir / GALLERY_IMAGES, ignore_errors=True)  # images of experiments since removed
    keyframe_figure(plain, figures_dir / KEYFRAME_FIGURE)
    trained = training_videos(root)
    showcase_figure(plain, "random", QUALITATIVE, "Fig. 3", figures_dir / QUALITATIVE_FIGURE, trained)
    showcase_figure(plain, "unseen", SEEN_UNSEEN, "Fig. 4, seen vs unseen concepts", figures_dir / SEEN_UNSEEN_FIGURE,
                    trained)
    (figures_dir / GALLERY).write_text(gallery_html(plain, figures_dir / GALLERY, trained))
    (figures_dir / FAILURES_PAGE).write_text(failures_html(Path(root), figures_dir / FAILURES_PAGE))
    return every
