"""The paper's figures from the evaluated runs: Fig. 5 (the OCR per imagined keyframe), Figs. 3 and 4
(one showcase task imagined by each model)."""

from __future__ import annotations

from pathlib import Path

from seepp.core.grammar import N_SLOTS
from seepp.core.paths import MANIFEST_DIR, SHOWCASE_DIR
from seepp.core.registry import MODELS, SPLITS
from seepp.core.stats import wilson
from seepp.data.manifest import VIDEOS_FILE, read_videos
from seepp.data.splits import train_test
from seepp.evaluation.records import split_rows
from seepp.report.runs import NAMES, Run, distinct_runs
from seepp.report.tables import CHANCE, PAPER_SPLIT, PAPER_TABLE_II

def judged_curve(scores: dict) -> tuple[list | str, str]:
    """The per-keyframe curve against the plan by the judge, where the run was judged, else by the OCR."""
    judged = (scores.get("final_board") or {}).get("by_judge_per_keyframe")
    return (judged, "judge") if isinstance(judged, list) else (scores.get("per_keyframe"), "ocr")


def keyframe_plot(runs: list[Run]):
    """The paper's Fig. 5: per keyframe, the judge's color, letter and letter & color accuracy against the
    plan (the OCR's for runs evaluated before the judge), a line per evaluated run that has a plan, and the
    paper's own final-keyframe values (its Table II; it publishes no per-keyframe numbers) as stars. Each
    run is a color per model and a dash per split, nudged sideways so no line hides another; the legend
    sits under the panels. -> the matplotlib figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(12, 5.4), sharey=True, layout="constrained")
    curves = [(run, *judged_curve(run.video["ocr_vs_plan"])) for run in distinct_runs(runs)]
    curves = [(run, curve, reader) for run, curve, reader in curves if isinstance(curve, list)]
    palette = plt.get_cmap("tab10").colors
    nudge = min(0.08, 0.4 / max(len(curves), 1))
    for axis, (key, title) in zip(axes, (("color", "Color"), ("letter", "Letter"), ("both", "Letter & color"))):
        for i, (run, curve, reader) in enumerate(curves):
            model, split, mode = run.key
            x = [row["keyframe"] + (i - (len(curves) - 1) / 2) * nudge for row in curve]
            y = [row[key] for row in curve]
            intervals = [wilson(round(row[key] * row["slots"] / 100), row["slots"]) if row.get("slots") else None
                         for row in curve]
            error = None
            if all(intervals):  # the 95 % Wilson interval of each point (runs saved before it have none)
                error = [[v - low for v, (low, _) in zip(y, intervals)], [high - v for v, (_, high) in zip(y, intervals)]]
            axis.errorbar(x, y, yerr=error, capsize=3, color=palette[list(MODELS).index(model) % len(palette)],
                          linestyle="-" if split == "random" else "--", marker="o" if split == "random" else "s",
                          label=f"{NAMES.get(model, model)}, {split}" + ("" if mode == "keyframe" else f", {mode}")
                          + ("" if reader == "judge" else " (the OCR: not re-judged)"))
        for model, published in PAPER_TABLE_II.items():
            if published["color"] is not None:  # a model with a plan: the others' letters are against the word
                axis.scatter([N_SLOTS + 0.25], [published[key]], marker="*", s=160, edgecolor="black", zorder=3,
                             color=palette[list(MODELS).index(model) % len(palette)],
                             label=f"the paper's {NAMES[model]}, final keyframe (its Table II, {PAPER_SPLIT})"
                             if key == "color" else None)
        axis.axhline(CHANCE[key], color="gray", linestyle=":", label="chance" if key == "color" else None)
        axis.set(title=title, xlabel="keyframe", xticks=list(range(1, N_SLOTS + 1)), ylim=(0, 100))
        axis.grid(alpha=0.3)
    axes[0].set_ylabel("% of planned objects")
    figure.suptitle("The judge on imagined keyframes against the plan (planner: constrained decoding, true objects; "
                    "bars: 95 % Wilson intervals)", fontsize=9)
    handles = dict(zip(*reversed(axes[0].get_legend_handles_labels())))
    if handles:  # the runs first, then the paper's stars, then chance
        order = sorted(handles, key=lambda label: (label == "chance", label.startswith("the paper's")))
        figure.legend([handles[label] for label in order], order, loc="outside lower center", ncol=2, fontsize=8)
    return figure


def keyframe_figure(runs: list[Run], path) -> None:
    import matplotlib.pyplot as plt

    figure = keyframe_plot(runs)
    figure.savefig(path, dpi=100)
    plt.close(figure)


def _showcase_rows(run: Run, video_id: str) -> dict | None:
    png = run.read(f"{SHOWCASE_DIR}/{video_id}.png")
    return split_rows(png) if png else None


def training_videos(root) -> dict[str, frozenset[str]]:
    """Split -> the ids of its training videos, from the manifest ({} where it is absent)."""
    path = Path(root) / MANIFEST_DIR / VIDEOS_FILE
    if not path.is_file():
        return {}
    videos = read_videos(path.parent, ["video_id", *(f"split_{split}" for split in SPLITS)]).to_pylist()
    return {split: frozenset(ids["video_id"] for ids in train_test(videos, split)[0]) for split in SPLITS}


def run_label(run: Run, video_id: str = "", trained: dict[str, frozenset[str]] | None = None) -> str:
    """The run's model, split and mode; and whether the video shown is one it trained on (a showcase video of
    one split is often a training video of the other: the random split trains on most unseen-split tests)."""
    model, split, mode = run.key
    seen = video_id in (trained or {}).get(split, ())
    return (f"{NAMES.get(model, model)} ({split} split" + ("" if mode == "keyframe" else f", {mode}")
            + ("; trained on this video" if seen else "") + ")")


def showcase_figure(runs: list[Run], test_of: str, wanted: list[tuple[str, str]], title: str, path,
                    trained: dict[str, frozenset[str]] | None = None) -> None:
    """The first showcase video from `test_of`'s test set: its ground truth, then each wanted (model, split)
    run that has evaluated, imagining it along its planner's plan (the paper's Figs. 3 and 4)."""
    from seepp.data.viz import labelled_rows

    chosen = {run.key[:2]: run for run in distinct_runs(runs) if run.key[2] == "keyframe" and run.showcase}
    shown = [chosen[key] for key in wanted if key in chosen]
    videos = [v for v in shown[0].showcase["videos"] if v["test_of"] == test_of] if shown else []
    if not videos:
        labelled_rows([], [title, f"no evaluated run has a showcase video of the {test_of} split yet: "
                                  "`dvc repro evaluate`, `seepp ablate`"]).save(path)
        return
    video = videos[0]
    rows = [("ground truth", _showcase_rows(shown[0], video["video_id"])["truth"])]
    rows += [(run_label(run, video["video_id"], trained), _showcase_rows(run, video["video_id"])["planner_plan"])
             for run in shown]
    plan = next((v["planner_plan"] for v in shown[0].showcase["videos"] if v["video_id"] == video["video_id"]),
                None)
    lines = [f"{title}: \"{video['task']}\" ({video['video_id']}, a test video of the {test_of} split)",
             "planner's plan: " + (" / ".join(plan) if plan else "none"),
             "ground truth: the dataset's own video (its order may differ from the planner's)"]
    labelled_rows(rows, lines).save(path)


QUALITATIVE = [("ecsm_copy", "random"), ("ecsm", "random"), ("ecsm_noplan", "random"), ("csm", "random"),
               ("svg_lp", "random")]
SEEN_UNSEEN = [("ecsm_copy", "unseen"), ("ecsm", "unseen"), ("csm", "unseen"), ("ecsm", "random")]
