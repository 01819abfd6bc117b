"""The paper's tables, with See-PP's runs beside the paper's own rows (metrics/tables.md).

A run is one evaluated (model, split, mode): its metrics/video.json. Runs come from the
workspace and from every DVC experiment (`dvc exp show`), so `dvc exp run -S model=csm`
adds a row.
"""

from __future__ import annotations

from dataclasses import dataclass

# The paper's Table I (keyframe prediction; its MSE and PSNR cannot both be per pixel in
# [0, 1]: PSNR 63.9 dB would mean MSE 4e-7, so its scales are not ours) and Table II
# (final keyframe, OCR against the plan; N/A where the model has no plan).
PAPER_TABLE_I = {
    "ecsm": {"mse": 0.027, "psnr": 63.865, "ssim": 0.997, "lpips": 0.096, "pvqa": 72.91},
    "ecsm_noplan": {"mse": 0.024, "psnr": 64.362, "ssim": 0.997, "lpips": 0.092, "pvqa": 71.74},
    "csm": {"mse": 0.028, "psnr": 63.777, "ssim": 0.997, "lpips": 0.093, "pvqa": 72.53},
    "svg_lp": {"mse": 0.025, "psnr": 64.154, "ssim": 0.997, "lpips": 0.099, "pvqa": 63.29},
}
PAPER_TABLE_II = {
    "ecsm": {"color": 51.67, "letter": 6.735, "both": 4.095},
    "ecsm_noplan": {"color": None, "letter": 3.179, "both": None},
    "csm": {"color": 22.737, "letter": 3.017, "both": 1.078},
    "svg_lp": {"color": None, "letter": 0.754, "both": None},
}
NAMES = {"ecsm": "See-PP (ECSM)", "ecsm_noplan": "See-PP w/o planning", "csm": "Planning w/ CSM",
         "svg_lp": "SVG-LP"}
PAPER_SPLIT = "random"  # the paper's tables are on its random split


@dataclass(frozen=True)
class Run:
    name: str  # "workspace" or the DVC experiment's name
    video: dict  # its metrics/video.json

    @property
    def key(self) -> tuple:
        return self.video["model"], self.video["split"], self.video.get("mode", "keyframe")


def _number(value, digits: int) -> str:
    if value is None or isinstance(value, str):
        return "n/a" if value in (None, "n/a") else str(value)
    return f"{value:.{digits}f}"


def _distinct(runs: list[Run]) -> list[Run]:
    """One run per (model, split, mode): the workspace's where it has one, else the first experiment."""
    chosen: dict[tuple, Run] = {}
    for run in runs:
        if run.key not in chosen or run.name == "workspace":
            chosen[run.key] = run
    order = list(NAMES)
    return sorted(chosen.values(), key=lambda r: (order.index(r.key[0]) if r.key[0] in order else 99, r.key[1:]))


def table_one(runs: list[Run]) -> str:
    lines = ["| model | split | mode | run | MSE ↓ | PSNR ↑ | SSIM ↑ | LPIPS ↓ | CVVDP (JOD) ↑ | PVQA ↑ |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for run in _distinct(runs):
        image = run.video["image_vs_truth"]["mean_over_samples"]
        best = run.video["image_vs_truth"]["best_of_n"]
        cells = [f"{_number(image[m], d)} ({_number(best[m], d)})"
                 for m, d in (("mse", 5), ("psnr", 2), ("ssim", 3), ("lpips", 3), ("cvvdp_jod", 2))]
        model, split, mode = run.key
        lines.append(f"| {NAMES.get(model, model)} | {split} | {mode} | {run.name} | " + " | ".join(cells) + " | n/a |")
    for model, row in PAPER_TABLE_I.items():
        lines.append(f"| {NAMES[model]}, the paper | {PAPER_SPLIT} | keyframe | published | {row['mse']} | "
                     f"{row['psnr']} | {row['ssim']} | {row['lpips']} | n/a | {row['pvqa']} |")
    return "\n".join(lines)


def table_two(runs: list[Run]) -> str:
    lines = ["| model | split | mode | run | color % | letter % | letter & color % |", "|---|---|---|---|---|---|---|"]
    for run in _distinct(runs):
        per_keyframe = run.video["ocr_vs_plan"]["per_keyframe"]
        if isinstance(per_keyframe, list):
            final = per_keyframe[-1]
            cells = [_number(final["color"], 2), _number(final["letter"], 2), _number(final["both"], 2)]
        else:  # no plan: the final frame's letters against the word, as the paper reports it
            cells = ["n/a", _number(run.video["final_frame_letter"]["accuracy"], 2), "n/a"]
        model, split, mode = run.key
        lines.append(f"| {NAMES.get(model, model)} | {split} | {mode} | {run.name} | " + " | ".join(cells) + " |")
    for model, row in PAPER_TABLE_II.items():
        cells = [_number(row[k], 3) for k in ("color", "letter", "both")]
        lines.append(f"| {NAMES[model]}, the paper | {PAPER_SPLIT} | keyframe | published | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def planner_table(planner: dict) -> str:
    lines = ["| planner | action success % | task success % | task success, novel words % | spelled in pybullet % |",
             "|---|---|---|---|---|"]
    for decoding in ("free", "constrained"):
        words, novel = planner[decoding]["test_words"], planner[decoding]["novel_test_words"]
        lines.append(f"| See-PP, {decoding} decoding ({planner['split']} split) | {words['action_success']} | "
                     f"{words['task_success']} | {novel['task_success']} | {planner[decoding]['simulator_spelled']} |")
    paper = planner["paper"]
    lines.append(f"| the paper (GPT-2-medium, blind) | {paper['action_success']} | {paper['task_success']} "
                 "| n/a | n/a |")
    return "\n".join(lines)


def tables_markdown(runs: list[Run], planner: dict | None) -> str:
    parts = [
        "# See-PP against the paper",
        "Written by the `report` stage from the evaluated runs (the workspace and every DVC experiment); "
        "the paper's rows are its published numbers.",
        "## Table I: imagined keyframes against the ground truth",
        table_one(runs),
        "*Each cell: the mean over the samples of each test video (in brackets: the best of them on that metric), "
        "then the mean over test videos, predicted frames only. MSE per pixel with frames in [0, 1]; PSNR in dB, "
        "peak 1; SSIM scikit-image's over the color frame; LPIPS lpips' AlexNet (n/a: its weights are not on "
        "disk); CVVDP ColorVideoVDP on the whole video, standard 4K display; PVQA n/a (no weights offline). The "
        "paper's MSE and PSNR are on scales of its own (PSNR 63.9 dB would be MSE 4e-7 per pixel in [0, 1]).*",
        "## Table II: the OCR on the final imagined keyframe, against the plan",
        table_two(runs),
        "*The planner plans each test task on its scene; the model imagines it; the OCR reads the final keyframe. "
        "Color, letter, letter & color: percent of the planned objects whose slot shows that attribute. Models "
        "without a plan: percent of the final board's 4 slots holding the word's letter (the paper's word-level "
        "measure).*",
    ]
    if planner is not None:
        parts += ["## The planner", planner_table(planner),
                  "*Action success: the share of steps, in order, that are executable and put the word's letter in "
                  "its slot; task success: plans whose 4 steps all do (the paper's measure).*"]
    return "\n\n".join(parts) + "\n"


def gather_runs(root, video_metrics) -> list[Run]:
    """The workspace's evaluated run and each DVC experiment's: its metrics/video.json at its
    commit. Experiments are read from their git refs (refs/exps/...), not through DVC, so
    this also works inside a running `dvc repro`, which holds DVC's lock."""
    import json
    import subprocess
    from pathlib import Path

    runs = []
    path = Path(root) / video_metrics
    if path.is_file():
        runs.append(Run("workspace", json.loads(path.read_text())))
    refs = subprocess.run(["git", "for-each-ref", "--format=%(refname)", "refs/exps"], cwd=root,
                          capture_output=True, text=True).stdout.split()
    for ref in sorted(refs):
        parts = ref.split("/")
        if len(parts) != 5 or len(parts[2]) != 2:  # refs/exps/ab/cdef.../NAME; not DVC's queue internals
            continue
        shown = subprocess.run(["git", "show", f"{ref}:{video_metrics}"], cwd=root, capture_output=True, text=True)
        if shown.returncode == 0:  # an experiment that never ran the evaluate stage has none
            runs.append(Run(ref.rsplit("/", 1)[-1], json.loads(shown.stdout)))
    return runs


def keyframe_figure(runs: list[Run], path) -> None:
    """The paper's Fig. 5: per keyframe, the OCR's color, letter and letter & color accuracy
    against the plan, a line per evaluated run that has a plan."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(10, 3.2), sharey=True)
    for axis, (key, title) in zip(axes, (("color", "Color"), ("letter", "Letter"), ("both", "Letter & color"))):
        for run in _distinct(runs):
            curve = run.video["ocr_vs_plan"]["per_keyframe"]
            if isinstance(curve, list):
                model, split, mode = run.key
                axis.plot([row["keyframe"] for row in curve], [row[key] for row in curve], marker="o",
                          label=f"{NAMES.get(model, model)}, {split}" + ("" if mode == "keyframe" else f", {mode}"))
        axis.set(title=title, xlabel="keyframe", xticks=[1, 2, 3, 4], ylim=(0, 100))
        axis.grid(alpha=0.3)
    axes[0].set_ylabel("% of planned objects")
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def write_report(root, out, figures_dir) -> list[Run]:
    """metrics/tables.md and the figures from every evaluated run; returns the runs it found."""
    import json
    from pathlib import Path

    from seepp.evaluate import KEYFRAME_FIGURE, VIDEO_METRICS

    runs = gather_runs(root, VIDEO_METRICS)
    planner_file = Path(root) / "metrics" / "planner.json"
    planner = json.loads(planner_file.read_text()) if planner_file.is_file() else None
    Path(out).write_text(tables_markdown(runs, planner))
    Path(figures_dir).mkdir(parents=True, exist_ok=True)
    keyframe_figure(runs, Path(figures_dir) / KEYFRAME_FIGURE)
    return runs

