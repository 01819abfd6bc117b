"""The paper's tables, with See-PP's runs beside the paper's own rows (metrics/tables.md).

A run is one evaluated (model, split, mode): its metrics/video.json, and the showcase its
evaluate stage imagined. Runs come from the workspace, from every DVC experiment (so
`dvc exp run -S model=csm` adds a row) and from the runs `seepp ablate` saved.
"""

from __future__ import annotations

import html
import json
import os
import shutil
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import yaml

from seepp.core.files import about_path, merge_metrics
from seepp.core.grammar import COLORS, LETTERS, N_SLOTS
from seepp.core.paths import (
    GALLERY,
    GALLERY_IMAGES,
    KEYFRAME_FIGURE,
    MANIFEST_DIR,
    QUALITATIVE_FIGURE,
    RUNS_DIR,
    SEEN_UNSEEN_FIGURE,
    SHOWCASE_DIR,
    SPELL_METRICS,
    TRAIN_METRICS,
    VIDEO_METRICS,
)
from seepp.core.registry import SPLITS
from seepp.data.manifest import VIDEOS_FILE, read_videos
from seepp.data.splits import train_test
from seepp.evaluation.records import HIGHER_IS_BETTER, SHOWCASE_INDEX, split_rows
from seepp.report.runs import experiment_refs, git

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
NAMES = {"ecsm_copy": "See-PP copy (ECSM + copy head)", "ecsm": "See-PP (ECSM)",
         "ecsm_noplan": "See-PP w/o planning", "csm": "Planning w/ CSM", "svg_lp": "SVG-LP"}
PAPER_SPLIT = "random"  # the paper's tables are on its random split
CHANCE = {"color": 100 / len(COLORS), "letter": 100 / len(LETTERS), "both": 100 / (len(COLORS) * len(LETTERS))}


def wilson(hits: int, total: int, z: float = 1.96) -> tuple[float, float] | None:
    """The 95 % Wilson score interval of hits/total, in percent to 2 places (None where nothing was counted):
    unlike the normal approximation it stays inside 0..100 and is honest at 0 or all hits of few slots."""
    if not total:
        return None
    p = hits / total
    centre = (p + z * z / (2 * total)) / (1 + z * z / total)
    half = z / (1 + z * z / total) * (p * (1 - p) / total + z * z / (4 * total * total)) ** 0.5
    return round(100 * max(0.0, centre - half), 2), round(100 * min(1.0, centre + half), 2)


SOURCES = ("workspace", "experiment", "saved")  # where a run's files are read from, preferred first


@dataclass(frozen=True)
class Run:
    name: str  # "workspace", the DVC experiment's name, or the saved run's folder name
    video: dict  # its metrics/video.json
    source: str = "workspace"
    read: Callable[[str], bytes | None] = field(default=lambda path: None, compare=False, repr=False)
    folder: Path | None = None  # where its files lie on disk (the workspace, a saved run); None: only in git

    @property
    def key(self) -> tuple:
        return self.video["model"], self.video["split"], self.video.get("mode", "keyframe")

    def json(self, path: str) -> dict | None:
        return _read_json(self.read, path)

    @cached_property  # read once: each figure and the gallery ask, and for a git-only run each read is a `git show`
    def showcase(self) -> dict | None:
        return self.json(f"{SHOWCASE_DIR}/{SHOWCASE_INDEX}")


def _read_json(read: Callable[[str], bytes | None], path: str) -> dict | None:
    """A JSON file through `read`; a metric file merged with its sidecar (about_path), where it has one."""
    data = read(str(path))
    if not data:
        return None
    about = read(about_path(path).as_posix())
    return merge_metrics(json.loads(data), json.loads(about) if about else None)


def _number(value, digits: int) -> str:
    if value is None or isinstance(value, str):
        return "n/a" if value in (None, "n/a") else str(value)
    return f"{value:.{digits}f}"


def _distinct(runs: list[Run]) -> list[Run]:
    """One run per (model, split, mode): the workspace's where it has one, else an experiment's (made since
    the ablation was saved), else the saved run's; the first of them in the order given."""
    chosen: dict[tuple, Run] = {}
    for run in runs:
        if run.key not in chosen or SOURCES.index(run.source) < SOURCES.index(chosen[run.key].source):
            chosen[run.key] = run
    order = list(NAMES)
    return sorted(chosen.values(), key=lambda r: (order.index(r.key[0]) if r.key[0] in order else 99, r.key[1:]))


IMAGE_COLUMNS = (("mse", 5), ("psnr", 2), ("ssim", 3), ("lpips", 3), ("cvvdp_jod", 2))


def _image_cells(image: dict) -> list[str]:
    """mean ± spread over test videos (best of n), each metric."""
    mean, spread, best = image["mean_over_samples"], image.get("std_over_videos", {}), image.get("best_of_n", {})
    cells = []
    for metric, digits in IMAGE_COLUMNS:
        cell = _number(mean[metric], digits)
        if isinstance(spread.get(metric), float):
            cell += f" ± {_number(spread[metric], digits)}"
        if metric in best:
            cell += f" ({_number(best[metric], digits)})"
        cells.append(cell)
    return cells


def _copy_initial_runs(runs: list[Run]) -> dict[str, Run]:
    """Split -> the first run (in table order) that scored copying the initial frame on its test videos."""
    found = {}
    for run in _distinct(runs):
        if "copy_initial" in run.video and run.key[2] == "keyframe":
            found.setdefault(run.key[1], run)
    return found


def _trained_on(run: Run) -> str:
    """How many videos the run's model trained on (and how many training videos it held out)."""
    train = run.json(str(TRAIN_METRICS)) or {}
    if "train_videos" not in train:
        return "n/a"
    held = train.get("held_out", {}).get("videos")
    return f"{train['train_videos']}" + (f" (+{held} held out)" if held else "")


def table_one(runs: list[Run]) -> str:
    lines = ["| model | split | mode | run | train videos | MSE ↓ | PSNR ↑ | SSIM ↑ | LPIPS ↓ | CVVDP (JOD) ↑ | PVQA ↑ |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for split, run in _copy_initial_runs(runs).items():
        cells = _image_cells(run.video["copy_initial"]["image_vs_truth"])
        lines.append(f"| copy the initial frame (no model) | {split} | keyframe | from {run.name} | none | "
                     + " | ".join(cells) + " | n/a |")
    for run in _distinct(runs):
        model, split, mode = run.key
        lines.append(f"| {NAMES.get(model, model)} | {split} | {mode} | {run.name} | {_trained_on(run)} | "
                     + " | ".join(_image_cells(run.video["image_vs_truth"])) + " | n/a |")
    for model, row in PAPER_TABLE_I.items():
        lines.append(f"| {NAMES[model]}, the paper | {PAPER_SPLIT} | keyframe | published | 4688 | {row['mse']} | "
                     f"{row['psnr']} | {row['ssim']} | {row['lpips']} | n/a | {row['pvqa']} |")
    return "\n".join(lines)


def _percent_cell(row: dict, key: str) -> str:
    """A percentage of slots with its 95 % Wilson interval and its slot count, where the row has them."""
    value, slots = row.get(key), row.get("slots")
    if not isinstance(value, float | int) or not slots:
        return _number(value, 2)
    low, high = wilson(round(value * slots / 100), slots)
    return f"{value:.2f} [{low:.2f}, {high:.2f}] of {slots}"


def _final_cells(scores: dict) -> list[str]:
    """Color, letter, letter & color on the final keyframe against the plan; without a plan, the final frame's
    letters against the word (the paper's word-level measure) in the letter column."""
    per_keyframe = scores.get("per_keyframe")
    if isinstance(per_keyframe, list):
        return [_percent_cell(per_keyframe[-1], key) for key in ("color", "letter", "both")]
    return ["n/a", _percent_cell(scores["final_frame_letter"], "accuracy"), "n/a"]


FEED_NAMES = {"constrained_true_objects": "constrained, true objects", "free_true_objects": "free, true objects",
              "constrained_read_objects": "constrained, objects read from pixels"}


def table_two(runs: list[Run]) -> str:
    lines = ["| model | split | mode | run | planner fed | color % | letter % | letter & color % |",
             "|---|---|---|---|---|---|---|---|"]
    lines.append("| chance (a letter and a color at random) | any | any | n/a | n/a | "
                 + " | ".join(f"{CHANCE[key]:.2f}" for key in ("color", "letter", "both")) + " |")
    for split, run in _copy_initial_runs(runs).items():
        lines.append(f"| copy the initial frame (no model) | {split} | keyframe | from {run.name} | "
                     f"{FEED_NAMES['constrained_true_objects']} | "
                     + " | ".join(_final_cells(run.video["copy_initial"])) + " |")
    for run in _distinct(runs):
        model, split, mode = run.key
        told = isinstance(run.video["ocr_vs_plan"].get("per_keyframe"), list)
        scores = {**run.video["ocr_vs_plan"], "final_frame_letter": run.video["final_frame_letter"]}
        feed = FEED_NAMES["constrained_true_objects"] if told else "none: told no plan"
        lines.append(f"| {NAMES.get(model, model)} | {split} | {mode} | {run.name} | {feed} | "
                     + " | ".join(_final_cells(scores)) + " |")
        for name, pipeline in run.video.get("pipelines", {}).items():
            lines.append(f"| {NAMES.get(model, model)} | {split} | {mode} | {run.name} | {FEED_NAMES[name]} | "
                         + " | ".join(_final_cells(pipeline)) + " |")
    for model, row in PAPER_TABLE_II.items():
        cells = [_number(row[k], 3) for k in ("color", "letter", "both")]
        lines.append(f"| {NAMES[model]}, the paper | {PAPER_SPLIT} | keyframe | published | blind GPT-2-medium | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def planner_table(planners: list[dict]) -> str:
    """A row per decoding for each split's planner (the first metrics/planner.json given per split)."""
    lines = ["| planner | spelled in pybullet % | task success % | task success, novel words % | action success % "
             "| valid plans, test videos whose word repeats a letter % |", "|---|---|---|---|---|---|"]
    by_split = {}
    for planner in planners:
        by_split.setdefault(planner["split"], planner)
    for split, planner in by_split.items():
        for decoding, label in (("free", "free decoding: the language model alone"),
                                ("constrained", "constrained decoding: valid by construction")):
            words, novel = planner[decoding]["test_words"], planner[decoding]["novel_test_words"]
            repeated = planner[decoding].get("videos_by_letters", {}).get("repeated")  # runs before it: n/a
            repeated_cell = f"{repeated['valid_plans']} of {repeated['videos']}" if repeated else "n/a"
            lines.append(f"| See-PP, {label} ({split} split) | {planner[decoding]['simulator_spelled']} | "
                         f"{words['task_success']} | {novel['task_success']} | {words['action_success']} | "
                         f"{repeated_cell} |")
    paper = planners[0]["paper"]
    lines.append(f"| the paper (GPT-2-medium, blind) | n/a | {paper['task_success']} | n/a | "
                 f"{paper['action_success']} | n/a |")
    return "\n".join(lines)


def _count_cell(hits: int, total: int) -> str:
    """hits of total as a percentage with its 95 % Wilson interval."""
    if not total:
        return "n/a"
    low, high = wilson(hits, total)
    return f"{100 * hits / total:.2f} [{low:.2f}, {high:.2f}]"


def table_three(runs: list[Run]) -> str | None:
    """Table III (beyond the paper): the see-plan-predict-act loop on each run's test scenes
    (metrics/spell.json); None where no run has one."""
    spelled = [(run, spell) for run in _distinct(runs) if (spell := run.json(str(SPELL_METRICS)))]
    if not spelled:
        return None
    checks = spelled[0][1]["checks"]
    ways = [("free_plan", "free plan alone, K = 1")] + [
        (f"{way}_k{k}", f"{label}, K = {k}") for k in checks
        for way, label in (("symbolic", "symbolic check"), ("imagined", "imagination check"),
                           ("any_valid", "ceiling: a valid plan among K"))]
    lines = ["| model | split | run | scenes | " + " | ".join(f"{label} %" for _, label in ways)
             + f" | imagined = executed board % | objects seen exactly % | rescued / lost against the free plan, "
               f"K = {max(checks)} |", "|---|---|---|---|" + "---|" * (len(ways) + 3)]
    for run, spell in spelled:
        model, split, _ = run.key
        scores = spell["success"]
        cells = [_count_cell(scores[way]["successes"], scores[way]["videos"]) if way in scores else "n/a"
                 for way, _ in ways]
        fidelity, seen = spell["fidelity"], spell.get("seen")  # runs saved before seen and against_free_plan
        against = spell.get("against_free_plan", {}).get(f"imagined_k{max(checks)}")
        lines.append(f"| {NAMES.get(model, model)} | {split} | {run.name} | {spell['test_videos']} | "
                     + " | ".join(cells) + f" | {_count_cell(fidelity['board_matches'], fidelity['plans'])} of "
                     f"{fidelity['plans']} | {_count_cell(seen['scenes'], spell['test_videos']) if seen else 'n/a'} | "
                     + (f"{against['rescued']} / {against['lost']}" if against else "n/a") + " |")
    return "\n".join(lines)


def _metric_notes(runs: list[Run]) -> str:
    """How each image metric was computed, in the evaluate stage's own words (metrics/video.about.json)."""
    how = next((run.video["image_vs_truth"].get("how") for run in runs if run.video["image_vs_truth"].get("how")), {})
    return " ".join(f"{name.upper().replace('_JOD', '')}: {text}." for name, text in how.items()
                    if name in HIGHER_IS_BETTER)


def tables_markdown(runs: list[Run], planners: list[dict]) -> str:
    parts = [
        "# See-PP against the paper",
        "Written by the `report` stage from the evaluated runs at the workspace's params but for model, split "
        "and mode (the workspace, every DVC experiment, every run `seepp ablate` saved in reports/runs/); the "
        "paper's rows are its published numbers. Figures: reports/fig3_qualitative.png, fig4_seen_unseen.png, "
        "fig5_keyframe_accuracy.png; every model on every showcase task: reports/gallery.html.",
        "## Table I: imagined keyframes against the ground truth",
        table_one(runs),
        "*Each cell: the mean over the samples of each test video, then the mean over test videos ± the standard "
        "deviation over test videos (in brackets: the best of the samples on that metric), predicted frames only. "
        "Copy the initial frame: the do-nothing baseline, the initial frame as every predicted frame, on the same "
        "test videos (a model that does not beat it has learned nothing the metric sees). Train videos: what the "
        "model trained on; held out: training-split videos it never trained on, scored each epoch to show "
        "overfitting (metrics/train_loss.json). " + _metric_notes(runs) + " The "
        "paper's MSE and PSNR are on scales of its own (PSNR 63.9 dB would be MSE 4e-7 per pixel in [0, 1]).*",
        "## Table II: the OCR on the final imagined keyframe, against the plan",
        table_two(runs),
        "*The planner plans each test task, fed as the row says (constrained: grammar-constrained decoding, which "
        "writes only valid plans; free: the language model alone; true objects: the scene's own; read from pixels: "
        "the objects the OCR's inventory reader lists in the initial frame); the model imagines it; the OCR reads "
        "the final keyframe. Color, letter, letter & color: percent of the planned objects whose slot shows that "
        "attribute, with the 95 % Wilson interval and the slot count (runs saved before these were recorded show "
        "the percentage alone). Models without a plan: percent of the final board's 4 slots holding the word's "
        "letter (the paper's word-level measure). Chance: a letter (1 in 26) and a color (1 in 6) at random. Copy "
        "the initial frame: the OCR reading the unchanged initial board against the plan, which must come out near "
        "0 % (a check of the judge). The paper's rows: its blind planner, its own OCR.*",
    ]
    spell = table_three(runs)
    if spell:
        parts += ["## Table III (beyond the paper): see, plan, predict, then act", spell,
                  "*Each test scene from pixels (the `spell` stage): the OCR lists the initial frame's objects, the "
                  "planner writes K plans by free decoding (the greedy one, then sampled: the first K of the same "
                  "plans in every column), the model imagines each, and the plan each way chooses is executed by the "
                  "scripted policy in pybullet on the scene: success when pybullet's board spells the word (95 % "
                  "Wilson interval). Symbolic check: the first plan valid for the word naming only objects the OCR "
                  "listed. Imagination check: a plan whose imagined final board the OCR reads as the word and as "
                  "the plan's own board (letter and color in every slot), the most confident; none accepted is a "
                  "failure. Ceiling: some plan of the K is valid on the scene's true objects (no check can do better "
                  "with these plans). Imagined = executed: of the plans executed, how often the OCR's reading of the "
                  "imagined final board is pybullet's board, letter and color in every slot. Objects seen exactly: "
                  "scenes whose initial frame the OCR lists right, what every way plans on. Rescued / lost: scenes "
                  "the imagination check spells and the free plan does not, and the other way (metrics/spell.json "
                  "names each lost scene and how to replay it with `seepp spell`).*"]
    if planners:
        parts += ["## The planner", planner_table(planners),
                  "*Spelled in pybullet: each test video's plan executed by the scripted policy on the video's own "
                  "scene, the board read back. Task success: plans whose 4 steps all put the word's letter in its "
                  "slot (the paper's measure, on unique test words); action success: the share of such steps. "
                  "Constrained decoding can write only valid plans for the scene's objects, so its 100 % is true by "
                  "construction, not a result; free decoding is the language model's own skill.*"]
    return "\n\n".join(parts) + "\n"


VARIED = ("model", "split", "video.mode")  # what an ablation varies; runs must agree on every other param
# How many training videos are held out to watch overfitting: runs saved before it (none held out) still share
# the tables, Table I's "train videos" column saying what each trained on.
TRAINING_SET = ("video.held_out",)
OWN_PARAMS = {"ecsm_copy": ("video.copy",)}  # read by that model alone: a run of another model agrees whatever they say


def _shared_params(text: bytes | None, model: str | None = None) -> dict | None:
    """A params.yaml without the VARIED keys and the params only models other than `model` read
    (None: no params file)."""
    if not text:
        return None
    params = yaml.safe_load(text) or {}
    ignored = VARIED + TRAINING_SET + tuple(key for owner, keys in OWN_PARAMS.items() if owner != model for key in keys)
    for dotted in ignored:
        *parents, leaf = dotted.split(".")
        node = params
        for key in parents:
            node = node.get(key) if isinstance(node, dict) else None
        if isinstance(node, dict):
            node.pop(leaf, None)
    return params


def _file_reader(folder: Path) -> Callable[[str], bytes | None]:
    return lambda path: (folder / path).read_bytes() if (folder / path).is_file() else None


def _git_reader(root: Path, ref: str) -> Callable[[str], bytes | None]:
    def read(path: str) -> bytes | None:
        shown = git(root, "show", f"{ref}:{path}")
        return shown.stdout if shown.returncode == 0 else None

    return read


def gather_runs(root, comparable_only: bool = True) -> list[Run]:
    """Every evaluated run at the workspace's params (but for VARIED; every run at all unless
    `comparable_only`): the workspace's own, each DVC experiment's (its files at its commit, read with
    git from refs/exps, not through DVC, so this also works inside a running `dvc repro`, which holds
    DVC's lock), and each run `seepp ablate` saved under reports/runs/ (which a fresh clone, having no
    experiment refs, still has)."""
    root = Path(root)
    candidates = [("workspace", "workspace", _file_reader(root), root)]
    saved = sorted(p.name for p in (root / RUNS_DIR).iterdir() if p.is_dir()) if (root / RUNS_DIR).is_dir() else []
    for name, ref in experiment_refs(root).items():
        if name not in saved:  # a saved experiment is read from its saved copy
            candidates.append((name, "experiment", _git_reader(root, ref), None))
    candidates += [(name, "saved", _file_reader(root / RUNS_DIR / name), root / RUNS_DIR / name) for name in saved]
    workspace = _file_reader(root)("params.yaml")
    runs = []
    for name, source, read, folder in candidates:
        metrics = _read_json(read, VIDEO_METRICS)
        if not metrics:  # no evaluate stage run: no metrics
            continue
        if "model" not in metrics:  # its sidecar is missing (a half-copied run): one run left out, not the report
            print(f"report: left out run {name} ({source}): {VIDEO_METRICS} names no model "
                  f"(no {about_path(VIDEO_METRICS).as_posix()} beside it)", file=sys.stderr)
            continue
        if not comparable_only or (_shared_params(read("params.yaml"), metrics.get("model"))
                                    == _shared_params(workspace, metrics.get("model"))):
            runs.append(Run(name, metrics, source, read, folder))
    return runs


def _final(scores: dict | None, key: str = "both"):
    per_keyframe = (scores or {}).get("per_keyframe")
    return per_keyframe[-1].get(key) if isinstance(per_keyframe, list) and per_keyframe else None


def headline(run: Run) -> dict:
    """A run's few numbers that say how it did, for `seepp exps`: one row of a terminal-wide table."""
    model, split, mode = run.key
    train = run.json(str(TRAIN_METRICS)) or {}
    held = train.get("held_out", {})
    spell = run.json(str(SPELL_METRICS)) or {}
    checked = f"imagined_k{max(spell['checks'])}" if spell else None
    return {"run": run.name, "source": run.source, "model": model, "split": split, "mode": mode,
            "ssim": run.video["image_vs_truth"]["mean_over_samples"].get("ssim"),
            "copy_initial_ssim": run.video.get("copy_initial", {}).get("image_vs_truth", {}).get(
                "mean_over_samples", {}).get("ssim"),
            "final_letter": run.video.get("final_frame_letter", {}).get("accuracy"),
            "final_both": _final(run.video.get("ocr_vs_plan")),
            "free_planner_both": _final(run.video.get("pipelines", {}).get("free_true_objects")),
            "train_videos": train.get("train_videos"),
            "held_out_imagined_mse": held.get("rollout_mse"), "held_out_copy_initial_mse": held.get("copy_initial_mse"),
            "spelled_imagination_checked": spell["success"][checked]["success"] if spell else None,
            "spelled_free_plan": spell["success"]["free_plan"]["success"] if spell else None}


def keyframe_figure(runs: list[Run], path) -> None:
    """The paper's Fig. 5: per keyframe, the OCR's color, letter and letter & color accuracy
    against the plan, a line per evaluated run that has a plan."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(10, 3.4), sharey=True)
    for axis, (key, title) in zip(axes, (("color", "Color"), ("letter", "Letter"), ("both", "Letter & color"))):
        for run in _distinct(runs):
            curve = run.video["ocr_vs_plan"]["per_keyframe"]
            if isinstance(curve, list):
                model, split, mode = run.key
                x, y = [row["keyframe"] for row in curve], [row[key] for row in curve]
                intervals = [wilson(round(row[key] * row["slots"] / 100), row["slots"]) if row.get("slots") else None
                             for row in curve]
                error = None
                if all(intervals):  # the 95 % Wilson interval of each point (runs saved before it have none)
                    error = [[v - low for v, (low, _) in zip(y, intervals)],
                             [high - v for v, (_, high) in zip(y, intervals)]]
                axis.errorbar(x, y, yerr=error, marker="o", capsize=3,
                              label=f"{NAMES.get(model, model)}, {split}" + ("" if mode == "keyframe" else f", {mode}"))
        axis.axhline(CHANCE[key], color="gray", linestyle=":", label="chance" if key == "color" else None)
        axis.set(title=title, xlabel="keyframe", xticks=list(range(1, N_SLOTS + 1)), ylim=(0, 100))
        axis.grid(alpha=0.3)
    axes[0].set_ylabel("% of planned objects")
    figure.suptitle("The OCR on imagined keyframes against the plan (planner: constrained decoding, true objects; "
                    "bars: 95 % Wilson intervals)", fontsize=9)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=8)
    figure.tight_layout()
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


def _label(run: Run, video_id: str = "", trained: dict[str, frozenset[str]] | None = None) -> str:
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

    chosen = {run.key[:2]: run for run in _distinct(runs) if run.key[2] == "keyframe" and run.showcase}
    shown = [chosen[key] for key in wanted if key in chosen]
    videos = [v for v in shown[0].showcase["videos"] if v["test_of"] == test_of] if shown else []
    if not videos:
        labelled_rows([], [title, f"no evaluated run has a showcase video of the {test_of} split yet: "
                                  "`dvc repro evaluate`, `seepp ablate`"]).save(path)
        return
    video = videos[0]
    rows = [("ground truth", _showcase_rows(shown[0], video["video_id"])["truth"])]
    rows += [(_label(run, video["video_id"], trained), _showcase_rows(run, video["video_id"])["planner_plan"])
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


GALLERY_ROWS = ("ground truth", "along the true plan", "along its planner's plan")  # a showcase PNG's rows, top down


def _board_text(reading: dict) -> str:
    """An OCR reading's board as `red M, blue A, -, green E` (`-`: read empty)."""
    return ", ".join("-" if slot is None else f"{slot['color']} {slot['letter']}" for slot in reading["board"])


def gallery_html(runs: list[Run], page: Path, trained: dict[str, frozenset[str]] | None = None) -> str:
    """A static page: each showcase task with its plan, the ground truth and every run's imagined
    keyframes. Images are the runs' own showcase PNGs where they lie on disk; an experiment only in
    git has its PNGs written beside the page (gallery/NAME/)."""
    distinct = [run for run in _distinct(runs) if run.showcase]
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
            label = html.escape(_label(run, video_id, trained))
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


def write_report(root, out, figures_dir) -> list[Run]:
    """metrics/tables.md, the figures and the gallery from every evaluated run; returns the runs it found."""
    runs = gather_runs(root)
    planners = [planner for planner in (run.json("metrics/planner.json") for run in _distinct(runs)) if planner]
    workspace = _read_json(_file_reader(Path(root)), "metrics/planner.json")
    if workspace:
        planners.insert(0, workspace)
    Path(out).write_text(tables_markdown(runs, planners))
    figures_dir = Path(figures_dir)
    figures_dir.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(figures_dir / GALLERY_IMAGES, ignore_errors=True)  # images of experiments since removed
    keyframe_figure(runs, figures_dir / KEYFRAME_FIGURE)
    trained = training_videos(root)
    showcase_figure(runs, "random", QUALITATIVE, "Fig. 3", figures_dir / QUALITATIVE_FIGURE, trained)
    showcase_figure(runs, "unseen", SEEN_UNSEEN, "Fig. 4, seen vs unseen concepts", figures_dir / SEEN_UNSEEN_FIGURE,
                    trained)
    (figures_dir / GALLERY).write_text(gallery_html(runs, figures_dir / GALLERY, trained))
    return runs
