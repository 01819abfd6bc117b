"""Variance over training seeds (issue 43, item 8): each (model, split, mode) trained from more than one
draw (`seepp ablate --train-seeds 1,2`, params.yaml's train_seed) gets a row with every draw's headline
numbers, their mean and their range, beside the interval the main tables give its pipeline-seed run."""

from __future__ import annotations

from seepp.core.paths import PLANNER_METRICS
from seepp.report.runs import Run, distinct_runs, final_board, headline

MEASURES = (  # (column, the number of a run): each a percent, None where the run lacks it
    ("final board, judge, letter & color %", lambda run, h: final_board(run.video.get("ocr_vs_plan"), "judge")),
    ("loop: imagination check, K = max %", lambda run, h: h["spelled_imagination_checked"]),
    ("loop: free plan alone %", lambda run, h: h["spelled_free_plan"]),
    ("planner: free task success %", lambda run, h: _planner(run, "test_words", "task_success")),
    ("planner: free valid plans, repeated letter %", lambda run, h: _planner(run, "videos_by_letters", "repeated",
                                                                             "valid_plans")),
)


def _planner(run: Run, *keys: str):
    value = (run.json(str(PLANNER_METRICS)) or {}).get("free")
    for key in keys:
        value = value.get(key) if isinstance(value, dict) else None
    return value


def _cell(values: list) -> str:
    known = [v for v in values if v is not None]
    if len(known) < 2:
        return "n/a"
    listed = " / ".join("-" if v is None else f"{v:.2f}" for v in values)
    return f"{listed}: mean {sum(known) / len(known):.2f}, range {min(known):.2f}-{max(known):.2f}"


def seeds_table(runs: list[Run]) -> str | None:
    """A row per (model, split, mode, variant) with two or more training draws; None when none has."""
    groups: dict[tuple, list[Run]] = {}
    for run in distinct_runs(runs):
        groups.setdefault((*run.key, run.variant), []).append(run)
    rows = []
    for (model, split, mode, _), drawn in groups.items():
        if len(drawn) < 2:
            continue
        seeds = ", ".join("the seed" if run.draw is None else str(run.draw) for run in drawn)
        numbers = [(run, headline(run)) for run in drawn]
        cells = [_cell([measure(run, h) for run, h in numbers]) for _, measure in MEASURES]
        rows.append(f"| {drawn[0].label} | {split} | {mode} | {seeds} | " + " | ".join(cells) + " |")
    if not rows:
        return None
    header = "| model | split | mode | training seeds | " + " | ".join(name for name, _ in MEASURES) + " |"
    return "\n".join([header, "|" + "---|" * (4 + len(MEASURES)), *rows])
