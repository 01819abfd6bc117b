"""The paper's Tables I, II and III and the planner's table (metrics/tables.md), See-PP's runs beside the
paper's own rows, each with its baselines, chance levels and 95 % Wilson intervals."""

from __future__ import annotations

from seepp.core.grammar import COLORS, LETTERS
from seepp.core.paths import TRAIN_METRICS
from seepp.core.stats import wilson
from seepp.evaluation.records import HIGHER_IS_BETTER
from seepp.report.loop_table import table_three
from seepp.report.paired_table import paired_table
from seepp.report.runs import NAMES, Run, distinct_runs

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
PAPER_SPLIT = "random"  # the paper's tables are on its random split
CHANCE = {"color": 100 / len(COLORS), "letter": 100 / len(LETTERS), "both": 100 / (len(COLORS) * len(LETTERS))}


def _number(value, digits: int) -> str:
    if value is None or isinstance(value, str):
        return "n/a" if value in (None, "n/a") else str(value)
    return f"{value:.{digits}f}"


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
    for run in distinct_runs(runs):
        if "copy_initial" in run.video and run.key[2] == "keyframe":
            found.setdefault(run.key[1], run)
    return found


def _trained_on(run: Run) -> str:
    """How many videos the run's model trained on (how many training videos it held out), and for how many epochs."""
    train = run.json(str(TRAIN_METRICS)) or {}
    if "train_videos" not in train:
        return "n/a"
    held, epochs = train.get("held_out", {}).get("videos"), train.get("epochs")
    return (f"{train['train_videos']}" + (f" (+{held} held out)" if held else "")
            + (f", {epochs} epoch{'s' * (epochs != 1)}" if epochs else ""))


def table_one(runs: list[Run]) -> str:
    lines = ["| model | split | mode | run | train videos | MSE ↓ | PSNR ↑ | SSIM ↑ | LPIPS ↓ | CVVDP (JOD) ↑ | PVQA ↑ |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for split, run in _copy_initial_runs(runs).items():
        cells = _image_cells(run.video["copy_initial"]["image_vs_truth"])
        lines.append(f"| copy the initial frame (no model) | {split} | keyframe | from {run.name} | none | "
                     + " | ".join(cells) + " | n/a |")
    for run in distinct_runs(runs):
        _, split, mode = run.key
        lines.append(f"| {run.label} | {split} | {mode} | {run.name} | {_trained_on(run)} | "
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
NOT_JUDGED = "not re-judged"  # a run evaluated before the judge existed


def _judge_cells(scores: dict, ceiling: dict | None, told: bool) -> list[str]:
    """The judge's final board (color, letter, letter & color; every test item counted), its ceiling on the
    true final keyframes, the OCR's letter & color and the slots the two read alike; a run evaluated before
    the judge: the OCR's final keyframe alone, as it was scored then (plans that failed left out)."""
    board = scores.get("final_board")
    keys = ("color", "letter", "both") if told else ("letter",)
    if not isinstance(board, dict) or "by_judge" not in board:
        ocr = _final_cells(scores)[2 if told else 1]
        return [NOT_JUDGED] * 4 + [f"{ocr} (failed plans left out)" if told else ocr, "n/a"]
    judged, ocr = board["by_judge"], board["by_ocr"]
    cells = [_percent_cell(judged, key) if key in keys else "n/a" for key in ("color", "letter", "both")]
    cells.append(_percent_cell((ceiling or {}).get("by_judge", {}), "both" if told else "letter"))
    cells.append(_percent_cell(ocr, "both" if told else "letter"))
    agree = board["readers_agree"]
    cells.append(_percent_cell({"slots": agree["slots"], "p": agree["percent"]}, "p"))
    failed = judged.get("failed_slots")
    if failed:
        cells[2 if told else 1] += f" ({failed} slots of failed plans)"
    return cells


def table_two(runs: list[Run]) -> str:
    lines = ["| model | split | mode | run | planner fed | color % | letter % | letter & color % | judge's ceiling: "
             "the true final keyframe % | OCR (the loop's reader), letter & color % | readers agree, slots % |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    lines.append("| chance (a letter and a color at random) | any | any | n/a | n/a | "
                 + " | ".join(f"{CHANCE[key]:.2f}" for key in ("color", "letter", "both")) + " | n/a | n/a | n/a |")
    for split, run in _copy_initial_runs(runs).items():
        ceiling = run.video.get("readers", {}).get("ground_truth_final")
        lines.append(f"| copy the initial frame (no model) | {split} | keyframe | from {run.name} | "
                     f"{FEED_NAMES['constrained_true_objects']} | "
                     + " | ".join(_judge_cells(run.video["copy_initial"], ceiling, True)) + " |")
    for run in distinct_runs(runs):
        _, split, mode = run.key
        told = isinstance(run.video["ocr_vs_plan"].get("per_keyframe"), list)
        ceiling = run.video.get("readers", {}).get("ground_truth_final")
        scores = {**run.video["ocr_vs_plan"], "final_frame_letter": run.video["final_frame_letter"]}
        feed = FEED_NAMES["constrained_true_objects"] if told else "none: told no plan"
        lines.append(f"| {run.label} | {split} | {mode} | {run.name} | {feed} | "
                     + " | ".join(_judge_cells(scores, ceiling, told)) + " |")
        for name, pipeline in run.video.get("pipelines", {}).items():
            lines.append(f"| {run.label} | {split} | {mode} | {run.name} | {FEED_NAMES[name]} | "
                         + " | ".join(_judge_cells(pipeline, ceiling, True)) + " |")
    for model, row in PAPER_TABLE_II.items():
        cells = [_number(row[k], 3) for k in ("color", "letter", "both")]
        lines.append(f"| {NAMES[model]}, the paper | {PAPER_SPLIT} | keyframe | published | blind GPT-2-medium | "
                     + " | ".join(cells) + " | n/a | its own OCR | n/a |")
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


def _metric_notes(runs: list[Run]) -> str:
    """How each image metric was computed, in the evaluate stage's own words (metrics/video.about.json)."""
    how = next((run.video["image_vs_truth"].get("how") for run in runs if run.video["image_vs_truth"].get("how")), {})
    return " ".join(f"{name.upper().replace('_JOD', '')}: {text}." for name, text in how.items()
                    if name in HIGHER_IS_BETTER)


TABLE_TWO_NOTE = (
    "*The planner plans each test task, fed as the row says (constrained: grammar-constrained decoding, which "
    "writes only valid plans; free: the language model alone; true objects: the scene's own; read from pixels: "
    "the objects the OCR's inventory reader lists in the initial frame); the model imagines it; the judge reads "
    "the final keyframe. The judge (models/judge, `judge` stage) is a reader trained on fresh rendered scenes "
    "alone: no copied or pasted letter, no model's output, no test or validation scene, its epoch chosen on the "
    "validation sides. Color, letter, letter & color: percent of the planned objects whose slot shows that "
    "attribute, every test item counted (a plan that did not parse or could not execute counts its slots "
    "wrong), with the 95 % Wilson interval and the slot count. Models without a plan: percent of the final "
    "board's 4 slots holding the word's letter (the paper's word-level measure). The judge's ceiling: what it "
    "reads on the true final keyframes of the same test videos (a model cannot be read higher than its judge "
    "reads the truth). OCR: the loop's reader, trained with letters drawn as ecsm_copy draws them, so it is no "
    "judge of ecsm_copy; readers agree: final-board slots the two read alike. Not re-judged: a run evaluated "
    "before the judge existed, its OCR reading as it was scored then. Chance: a letter (1 in 26) and a color "
    "(1 in 6) at random. Copy the initial frame: the unchanged initial board read against the plan, which must "
    "come out near 0 % (a check of the judge). The paper's rows: its blind planner, its own OCR.*")


def tables_markdown(runs: list[Run], planners: list[dict], seeds: str | None = None) -> str:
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
        "## Table II: the final imagined keyframe, read by the independent judge, against the plan",
        table_two(runs),
        TABLE_TWO_NOTE,
    ]
    spell = table_three(runs)
    if spell:
        parts += ["## Table III (beyond the paper): see, plan, predict, then act", spell,
                  "*Each test scene from pixels (the `spell` stage): the loop's reader lists the initial frame's "
                  "objects, the planner writes K plans by free decoding (the greedy one, then sampled: the first K of "
                  "the same plans in every column), the model imagines each, and the plan each way chooses is "
                  "executed by the scripted policy in pybullet on the scene: success when pybullet's board spells "
                  "the word (95 % Wilson interval; every test scene counted, a plan that did not parse or was not "
                  "accepted is a failure). The loop runs once with the OCR as its reader and once with the "
                  "independent judge in its place. Symbolic check: the first plan valid for the word naming only "
                  "objects the reader listed. Imagination check: a plan whose imagined final board the reader reads "
                  "as the word and as the plan's own board (letter and color in every slot), the most confident; "
                  "none accepted is a failure. Ceiling: some plan of the K is valid on the scene's true objects. "
                  "Imagined = executed: of the plans executed, how often the reader's reading of the imagined final "
                  "board is pybullet's board. Objects seen exactly: scenes whose initial frame the reader lists "
                  "right. The last two columns: scenes only the first way spells / only the second, with the exact "
                  "two-sided McNemar p on the same scenes; above 0.05 is no significant difference, and no gain is "
                  "claimed (metrics/spell.json names each scene the imagination check lost and how to replay it "
                  "with `seepp spell`).*"]
    paired = paired_table(runs)
    parts += ["## Model against model, paired", paired or "No split has two runs the judge has read video by video "
              "yet (runs evaluated before the judge keep no per-video records).",
              "*On the test videos both runs scored: per video, the percent of its final-board slots (letter and "
              "color; told no plan, letter) the judge read right over its samples, a failed plan's slots wrong; "
              "the mean difference with a 95 % paired-bootstrap interval over test videos (10000 draws) and its "
              "two-sided p; above 0.05 is no significant difference.*"]
    parts += ["## Across training seeds", seeds or "No model has been trained from more than one draw yet "
              "(`seepp ablate --train-seeds 1,2` trains each from others).",
              "*The same model, split and mode trained from each training seed (params.yaml's train_seed: the "
              "initial weights, the batch order and the augmentation; the data, held-out videos and evaluation "
              "keep the pipeline's seed), planner and video model alike: each draw's number, then their mean and "
              "range. The main tables' rows are the pipeline seed's draw, with their intervals over test items.*"]
    if planners:
        parts += ["## The planner", planner_table(planners),
                  "*Spelled in pybullet: each test video's plan executed by the scripted policy on the video's own "
                  "scene, the board read back. Task success: plans whose 4 steps all put the word's letter in its "
                  "slot (the paper's measure, on unique test words); action success: the share of such steps. "
                  "Constrained decoding can write only valid plans for the scene's objects, so its 100 % is true by "
                  "construction, not a result; free decoding is the language model's own skill.*"]
    return "\n\n".join(parts) + "\n"
