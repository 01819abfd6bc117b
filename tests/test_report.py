"""The report's tables, built from fixed metric files and from a git repository with a DVC experiment ref."""

import copy
import json
import re
import subprocess

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import yaml
from PIL import Image

from tests.conftest import REPO

from seepp.core.stats import mcnemar_exact
from seepp.report.figures import keyframe_figure
from seepp.report.gallery import gallery_html
from seepp.report.report import write_report
from seepp.report.runs import Run, gather_runs
from seepp.report.tables import PAPER_TABLE_II, table_one, table_three, table_two, tables_markdown

VIDEO = {
    "model": "ecsm", "split": "random", "mode": "keyframe", "test_videos": 2, "samples": 2,
    "image_vs_truth": {
        "mean_over_samples": {"mse": 0.00507, "psnr": 23.24115, "ssim": 0.81282, "lpips": "n/a", "cvvdp_jod": 7.93},
        "best_of_n": {"mse": 0.00505, "psnr": 23.25711, "ssim": 0.81307, "lpips": "n/a", "cvvdp_jod": 7.94}},
    "ocr_vs_plan": {"per_keyframe": [{"keyframe": k, "letter": 5.0 + k, "color": 30.0 + k, "both": 1.0 + k}
                                     for k in (1, 2, 3, 4)]},
    "final_frame_letter": {"accuracy": 4.17},
}
NOPLAN = {**copy.deepcopy(VIDEO), "model": "svg_lp", "ocr_vs_plan": {"per_keyframe": "n/a"},
          "final_frame_letter": {"accuracy": 1.5}}
# a run evaluated by today's evaluate stage: slot counts, spreads, the copy-initial baseline, the other feeds
CURVE = [{"keyframe": k, "slots": 2 * k, "letter": 50.0, "color": 100.0, "both": 50.0} for k in (1, 2, 3, 4)]
NOW = {**copy.deepcopy(VIDEO), "model": "ecsm_copy",
       "ocr_vs_plan": {"per_keyframe": CURVE}, "final_frame_letter": {"slots": 8, "accuracy": 50.0},
       "copy_initial": {"image_vs_truth": {"mean_over_samples": {"mse": 0.006, "psnr": 22.8, "ssim": 0.862,
                                                                "lpips": "n/a", "cvvdp_jod": 6.5},
                                          "std_over_videos": {"mse": 0.001, "psnr": 0.5, "ssim": 0.01,
                                                              "lpips": "n/a", "cvvdp_jod": 0.2}},
                        "per_keyframe": [{**row, "letter": 0.0, "color": 0.0, "both": 0.0} for row in CURVE],
                        "final_frame_letter": {"slots": 8, "accuracy": 0.0}},
       "pipelines": {"free_true_objects": {"per_keyframe": [{**row, "both": 25.0} for row in CURVE],
                                           "final_frame_letter": {"slots": 8, "accuracy": 25.0}}}}
NOW["image_vs_truth"]["std_over_videos"] = {"mse": 0.0001, "psnr": 0.1, "ssim": 0.002, "lpips": "n/a",
                                            "cvvdp_jod": 0.05}
PLANNER = {"split": "random", "paper": {"action_success": 93.72, "task_success": 86.99}, **{
    decoding: {"test_words": {"action_success": a, "task_success": t}, "novel_test_words": {"task_success": n},
               "simulator_spelled": s} for decoding, a, t, n, s in (("free", 96.76, 94.44, 94.29, 3.7),
                                                                     ("constrained", 100.0, 100.0, 100.0, 100.0))}}
PLANNER["free"]["videos_by_letters"] = {"repeated": {"videos": 4, "valid_plans": 50.0},
                                        "distinct": {"videos": 50, "valid_plans": 98.0}}


def test_table_one_rows_and_the_paper():
    lines = table_one([Run("workspace", VIDEO)]).splitlines()
    assert lines[2] == ("| See-PP (ECSM) | random | keyframe | workspace | n/a | 0.00507 (0.00505) | 23.24 (23.26) | "
                        "0.813 (0.813) | n/a (n/a) | 7.93 (7.94) | n/a |")
    paper = ("| See-PP (ECSM), the paper | random | keyframe | published | 4688 | 0.027 | 63.865 | 0.997 | 0.096 "
             "| n/a | 72.91 |")
    assert paper in lines
    assert len(lines) == 2 + 1 + 4


def test_table_two_final_keyframe_or_word_letters():
    lines = table_two([Run("exp-a", NOPLAN, "experiment"), Run("workspace", VIDEO)]).splitlines()
    assert lines[2] == ("| chance (a letter and a color at random) | any | any | n/a | n/a | 16.67 | 3.85 | 0.64 | n/a "
                        "| n/a | n/a |")
    # runs evaluated before the judge: its columns say so, the OCR's reading as scored then (keyframe 4)
    assert lines[3] == ("| See-PP (ECSM) | random | keyframe | workspace | constrained, true objects | not re-judged | "
                        "not re-judged | not re-judged | not re-judged | 5.00 (failed plans left out) | n/a |")
    assert lines[4] == ("| SVG-LP | random | keyframe | exp-a | none: told no plan | not re-judged | not re-judged | "
                        "not re-judged | not re-judged | 1.50 | n/a |")
    assert f"| {PAPER_TABLE_II['ecsm']['color']:.3f}" in "\n".join(lines)


def _board(letter, color, both, slots=8, failed=0):
    return {"slots": slots, "failed_slots": failed, "letter": letter, "color": color, "both": both}


JUDGED = copy.deepcopy(NOW)
JUDGED["ocr_vs_plan"]["final_board"] = {"by_ocr": _board(50.0, 100.0, 50.0), "by_judge": _board(75.0, 100.0, 75.0),
                                        "readers_agree": {"slots": 8, "percent": 75.0}}
JUDGED["copy_initial"]["final_board"] = {"by_ocr": _board(0.0, 0.0, 0.0), "by_judge": _board(0.0, 0.0, 0.0),
                                         "readers_agree": {"slots": 8, "percent": 100.0}}
JUDGED["pipelines"]["free_true_objects"]["final_board"] = {  # one of 3 plans failed: its 4 slots count wrong
    "by_ocr": _board(50.0, 50.0, 25.0, 12, 4), "by_judge": _board(50.0, 50.0, 25.0, 12, 4),
    "readers_agree": {"slots": 8, "percent": 100.0}}
JUDGED["ocr_vs_plan"]["final_board"]["by_judge_per_keyframe"] = CURVE
JUDGED["readers"] = {"ground_truth_final": {"by_ocr": _board(100.0, 100.0, 100.0), "by_judge": _board(100.0, 100.0, 87.5)}}


def test_table_two_the_judge_its_ceiling_the_ocr_and_their_agreement():
    lines = table_two([Run("workspace", JUDGED)]).splitlines()
    assert lines[3] == ("| copy the initial frame (no model) | random | keyframe | from workspace | constrained, true "
                        "objects | 0.00 [0.00, 32.44] of 8 | 0.00 [0.00, 32.44] of 8 | 0.00 [0.00, 32.44] of 8 | "
                        "87.50 [52.91, 97.76] of 8 | 0.00 [0.00, 32.44] of 8 | 100.00 [67.56, 100.00] of 8 |")
    assert lines[4] == ("| See-PP copy (ECSM + copy head) | random | keyframe | workspace | constrained, true objects "
                        "| 100.00 [67.56, 100.00] of 8 | 75.00 [40.93, 92.85] of 8 | 75.00 [40.93, 92.85] of 8 | "
                        "87.50 [52.91, 97.76] of 8 | 50.00 [21.52, 78.48] of 8 | 75.00 [40.93, 92.85] of 8 |")
    assert lines[5] == ("| See-PP copy (ECSM + copy head) | random | keyframe | workspace | free, true objects "
                        "| 50.00 [25.38, 74.62] of 12 | 50.00 [25.38, 74.62] of 12 | 25.00 [8.89, 53.23] of 12 (4 slots "
                        "of failed plans) | 87.50 [52.91, 97.76] of 8 | 25.00 [8.89, 53.23] of 12 | "
                        "100.00 [67.56, 100.00] of 8 |")


def test_table_one_has_the_copy_initial_baseline_and_spreads():
    lines = table_one([Run("workspace", NOW)]).splitlines()
    assert lines[2] == ("| copy the initial frame (no model) | random | keyframe | from workspace | none | 0.00600 ± 0.00100 "
                        "| 22.80 ± 0.50 | 0.862 ± 0.010 | n/a | 6.50 ± 0.20 | n/a |")
    assert lines[3].startswith("| See-PP copy (ECSM + copy head) | random | keyframe | workspace | n/a | 0.00507 ± 0.00010 "
                               "(0.00505) | 23.24 ± 0.10 (23.26) |")
    files = {"metrics/train.json": json.dumps({"train_videos": 530, "held_out": {"videos": 16}}).encode()}
    trained = table_one([Run("workspace", NOW, read=files.get)]).splitlines()
    assert trained[3].startswith("| See-PP copy (ECSM + copy head) | random | keyframe | workspace | 530 (+16 held out) |")


def test_one_row_per_model_split_and_mode_the_workspace_first():
    older = copy.deepcopy(VIDEO)
    older["image_vs_truth"]["mean_over_samples"]["ssim"] = 0.5
    text = table_one([Run("exp-old", older, "experiment"), Run("workspace", VIDEO)])
    assert "exp-old" not in text and text.count("| See-PP (ECSM) | random |") == 1
    unseen = {**copy.deepcopy(VIDEO), "split": "unseen"}
    both = table_one([Run("workspace", VIDEO), Run("exp-unseen", unseen, "experiment")])
    assert both.count("| See-PP (ECSM) | ") == 2


def test_markdown_has_every_table():
    text = tables_markdown([Run("workspace", VIDEO)], [PLANNER, {**PLANNER, "split": "unseen"}, PLANNER])
    assert text.count("\n| model |") == 2
    assert ("| See-PP, free decoding: the language model alone (random split) | 3.7 | 94.44 | 94.29 | 96.76 | "
            "50.0 of 4 |") in text
    assert "| See-PP, constrained decoding: valid by construction (random split) | 100.0 |" in text
    assert text.count("| 100.0 | n/a |") == 2  # a run from before the split was measured: n/a
    assert text.count("(random split) |") == 2 and text.count("(unseen split) |") == 2
    assert "*Each cell:" in text and "*The planner plans" in text


def _spell(successes: dict, board_matches: int, plans: int, seen: int | None = None, rescued_lost=None) -> dict:
    """metrics/spell.json as the stage writes it (seen and against_free_plan: None, as saved before them)."""
    ways = {way: {"videos": 10, "successes": n, "success": 10.0 * n} for way, n in successes.items()}
    spell = {"test_videos": 10, "k": 8, "checks": [4, 8], "success": ways,
             "fidelity": {"plans": plans, "board_matches": board_matches}}
    if seen is not None:
        rescued, lost = rescued_lost
        spell |= {"seen": {"scenes": seen, "exact": 10.0 * seen},
                  "against_free_plan": {f"imagined_k{k}": {"rescued": rescued, "lost": lost, "lost_scenes": []}
                                        for k in (4, 8)}}
    return spell


def test_table_three_has_each_way_of_choosing_with_intervals_for_each_run_with_a_spell_stage():
    assert table_three([Run("workspace", NOW)]) is None  # no spell stage run: no table
    ways = {"free_plan": 2, "symbolic_k4": 5, "imagined_k4": 4, "any_valid_k4": 6, "symbolic_k8": 8,
            "imagined_k8": 7, "any_valid_k8": 10}
    files = {"metrics/spell.json": json.dumps(_spell(ways, 9, 12, seen=9, rescued_lost=(6, 1))).encode()}
    lines = table_three([Run("workspace", NOW, read=files.get), Run("exp-a", NOPLAN, "experiment")]).splitlines()
    assert lines[0] == ("| model | split | run | loop's reader | scenes | free plan alone, K = 1 % | symbolic check, K = 4 % "
                        "| imagination check, K = 4 % | ceiling: a valid plan among K, K = 4 % | symbolic check, K = 8 % "
                        "| imagination check, K = 8 % | ceiling: a valid plan among K, K = 8 % | imagined = executed "
                        "board % | objects seen exactly % | imagination vs free plan, K = 8: only one / only the other, "
                        "exact McNemar | imagination vs symbolic check, K = 8 |")
    assert len(lines) == 3  # the run without metrics/spell.json has no row
    row = ("| See-PP copy (ECSM + copy head) | random | workspace | OCR | 10 | 20.00 [5.67, 50.98] | "
           "50.00 [23.66, 76.34] | 40.00 [16.82, 68.73] | 60.00 [31.27, 83.18] | 80.00 [49.02, 94.33] | "
           "70.00 [39.68, 89.22] | 100.00 [72.25, 100.00] | 75.00 [46.77, 91.11] of 12 | 90.00 [59.58, 98.21] | ")
    assert lines[2] == row + "6 / 1, p not computed | n/a |"  # saved before the paired tests
    saved_before = {"metrics/spell.json": json.dumps(_spell(ways, 9, 12)).encode()}
    assert table_three([Run("workspace", NOW, read=saved_before.get)]).splitlines()[2].endswith(
        " of 12 | n/a | n/a | n/a |")
    # today's spell stage: the paired tests, and the loop again with the judge as its reader
    spell = _spell(ways, 9, 12, seen=9, rescued_lost=(6, 1))
    spell["paired"] = {"imagined_k8_vs_free_plan": mcnemar_exact([1] * 7 + [0] * 3, [1] * 2 + [0] * 8),
                       "imagined_k8_vs_symbolic_k8": mcnemar_exact([1] * 7 + [0] * 3, [1] * 8 + [0] * 2)}
    spell["judge_as_reader"] = {key: spell[key] for key in ("success", "seen", "against_free_plan", "paired",
                                                            "fidelity")}
    files = {"metrics/spell.json": json.dumps(spell).encode()}
    lines = table_three([Run("workspace", NOW, read=files.get)]).splitlines()
    assert lines[2] == row + "5 / 0, p = 0.0625: no significant difference | 0 / 1, p = 1: no significant difference |"
    assert lines[3] == lines[2].replace("| OCR |", "| judge |")
    assert "## Table III" in tables_markdown([Run("workspace", NOW, read=files.get)], [])


def test_experiments_are_read_from_their_git_refs(tmp_path, git):
    (tmp_path / "metrics").mkdir()
    (tmp_path / "metrics" / "video.json").write_text(json.dumps(NOPLAN))
    git("add", ".")
    git("commit", "-qm", "an experiment's commit")
    git("update-ref", "refs/exps/ab/cdef0123/lucid-fern", git("rev-parse", "HEAD"))
    git("update-ref", "refs/exps/celery/stash", git("rev-parse", "HEAD"))  # DVC's queue: not an experiment
    (tmp_path / "metrics" / "video.json").write_text(json.dumps(VIDEO))  # the workspace moved on
    runs = gather_runs(tmp_path)
    assert [(r.name, r.video["model"]) for r in runs] == [("workspace", "ecsm"), ("lucid-fern", "svg_lp")]
    assert runs[1].json("metrics/video.json") == NOPLAN and runs[1].folder is None


def test_a_run_whose_metrics_name_no_model_is_left_out_with_a_line(tmp_path, capsys):
    """Its video.json holds the numbers, its video.about.json (model, split, mode) never arrived:
    the report leaves that run out and says so, instead of failing every other run's report."""
    (tmp_path / "metrics").mkdir()
    (tmp_path / "metrics" / "video.json").write_text(json.dumps(VIDEO))
    half = tmp_path / "reports" / "runs" / "ecsm_noplan-unseen" / "metrics"
    half.mkdir(parents=True)
    (half / "video.json").write_text(json.dumps({k: v for k, v in NOPLAN.items() if k not in ("model", "split", "mode")}))
    assert [r.name for r in gather_runs(tmp_path, comparable_only=False)] == ["workspace"]
    assert capsys.readouterr().err.splitlines() == [
        "report: left out run ecsm_noplan-unseen (saved): metrics/video.json names no model "
        "(no metrics/video.about.json beside it)"]


def test_keyframe_figure_draws_each_planned_run(tmp_path, monkeypatch):
    import matplotlib.axes
    from PIL import Image

    drawn, chance = [], []
    errorbar, axhline = matplotlib.axes.Axes.errorbar, matplotlib.axes.Axes.axhline
    monkeypatch.setattr(matplotlib.axes.Axes, "errorbar", lambda self, *a, **k: drawn.append(
        (k["label"], None if k["yerr"] is None else [round(v, 2) for v in k["yerr"][0]])) or errorbar(self, *a, **k))
    monkeypatch.setattr(matplotlib.axes.Axes, "axhline", lambda self, y, **k: chance.append(round(y, 2))
                        or axhline(self, y, **k))
    unseen = {**copy.deepcopy(VIDEO), "split": "unseen"}
    runs = [Run("workspace", JUDGED), Run("exp", unseen, "experiment"), Run("exp2", NOPLAN, "experiment")]
    keyframe_figure(runs, tmp_path / "fig.png")
    # 3 panels; SVG-LP has no plan; the run saved before slot counts has no error bars; the judge's curve where a
    # run was judged, the OCR's (said so) where not
    assert [label for label, _ in drawn] == ["See-PP copy (ECSM + copy head), random",
                                             "See-PP (ECSM), unseen (the OCR: not re-judged)"] * 3
    assert drawn[1][1] is None and drawn[0][1] == [65.76, 48.99, 39.03, 32.44]
    assert chance == [16.67, 3.85, 0.64]
    with Image.open(tmp_path / "fig.png") as image:
        assert image.size == (1200, 540)


def test_keyframe_figure_keeps_its_legend_off_the_panels_and_draws_the_papers_values():
    """The legend once covered the Color panel and equal curves hid each other: now it sits under the panels,
    each run is nudged sideways, and the paper's final-keyframe values (its Table II) are stars."""
    import matplotlib.pyplot as plt

    from seepp.report.figures import keyframe_plot

    unseen = {**copy.deepcopy(JUDGED), "split": "unseen"}
    figure = keyframe_plot([Run("workspace", JUDGED), Run("exp", unseen, "experiment")])
    figure.canvas.draw()
    (legend,) = figure.legends
    box = legend.get_window_extent()
    assert not any(box.overlaps(axis.get_window_extent()) for axis in figure.axes)
    labels = [text.get_text() for text in legend.get_texts()]
    assert labels[:2] == ["See-PP copy (ECSM + copy head), random", "See-PP copy (ECSM + copy head), unseen"]
    assert labels[2:] == ["the paper's See-PP (ECSM), final keyframe (its Table II, random)",
                          "the paper's Planning w/ CSM, final keyframe (its Table II, random)", "chance"]
    color = figure.axes[0]
    stars = [collection.get_offsets().tolist() for collection in color.collections if collection.get_label()
             and collection.get_label().startswith("the paper's")]
    assert stars == [[[4.25, 51.67]], [[4.25, 22.737]]]
    random_x, unseen_x = (container.lines[0].get_xdata() for container in color.containers)
    assert all(a < b for a, b in zip(random_x, unseen_x))  # the same keyframes, side by side
    plt.close(figure)


PARAMS = {"seed": 0, "split": "random", "model": "ecsm", "data": {"n_videos": 600}, "video": {"mode": "keyframe"}}


def _run_folder(folder, video, params, showcase=("v00001",), tile=8):
    """A run's files as evaluate writes them: params, metrics/video.json, a showcase of real PNGs."""
    (folder / "metrics").mkdir(parents=True)
    (folder / "params.yaml").write_text(yaml.safe_dump(params))
    (folder / "metrics" / "video.json").write_text(json.dumps(video))
    shown = folder / "reports" / "showcase"
    shown.mkdir(parents=True)
    entries = []
    for i, video_id in enumerate(showcase):
        rows = np.random.default_rng(i).integers(0, 255, (3 * tile, 5 * tile, 3), dtype=np.uint8)
        Image.fromarray(rows).save(shown / f"{video_id}.png")
        entries.append({"video_id": video_id, "test_of": "random" if i == 0 else "unseen",
                        "task": "Spell the word MATE",
                        "word": "MATE", "truth_plan": ["Pick and place the red M on the leftmost quarter of the board"],
                        "planner_plan": None if video["model"] == "svg_lp" else ["Pick <the> plan"]})
    (shown / "showcase.json").write_text(json.dumps({"model": video["model"], "rows": [], "videos": entries}))


def test_saved_runs_join_the_report_and_the_gallery_points_at_files_that_exist(tmp_path, monkeypatch):
    import seepp.data.viz

    drawn = []
    draw = seepp.data.viz.labelled_rows
    monkeypatch.setattr(seepp.data.viz, "labelled_rows",
                        lambda rows, lines: drawn.append((rows, lines)) or draw(rows, lines))
    subprocess.run(["git", "init", "-q"], cwd=tmp_path, check=True)
    _run_folder(tmp_path, VIDEO, PARAMS, showcase=("v00001", "v00002"))
    runs_dir = tmp_path / "reports" / "runs"
    _run_folder(runs_dir / "svg_lp-random", NOPLAN, {**PARAMS, "model": "svg_lp"}, showcase=("v00001", "v00002"))
    unseen = {**copy.deepcopy(VIDEO), "split": "unseen"}
    _run_folder(runs_dir / "ecsm-unseen", unseen, {**PARAMS, "split": "unseen"}, showcase=("v00001", "v00002"))
    other_profile = {**PARAMS, "data": {"n_videos": 24}}  # another profile's run: not comparable
    _run_folder(runs_dir / "ci-run", {**NOPLAN, "model": "csm"}, other_profile)

    manifests = tmp_path / "data" / "manifests"  # v00001: a random-split test video; v00002: an unseen-split one
    manifests.mkdir(parents=True)
    pq.write_table(pa.table({"video_id": ["v00001", "v00002"], "split_random": ["test", "train"],
                             "split_unseen": ["train", "test"]}), manifests / "videos.parquet")
    stale = tmp_path / "reports" / "gallery" / "removed-experiment" / "v00001.png"
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"an experiment since removed")
    runs = write_report(tmp_path, tmp_path / "metrics" / "tables.md", tmp_path / "reports")
    assert not stale.exists()
    assert [(r.name, r.source) for r in runs] == [("workspace", "workspace"), ("ecsm-unseen", "saved"),
                                                  ("svg_lp-random", "saved")]
    tables = (tmp_path / "metrics" / "tables.md").read_text()
    assert "| SVG-LP | random | keyframe | svg_lp-random |" in tables and "ci-run" not in tables
    page = tmp_path / "reports" / "gallery.html"
    sources = re.findall(r'<img class="imagined" src="([^"]+)"', page.read_text())
    truths = re.findall(r'<img class="truth" src="([^"]+)"', page.read_text())
    assert len(sources) == 2 * 3 and len(truths) == 2  # two showcase tasks, three runs; each task's truth once
    assert all((page.parent / source).is_file() for source in sources + truths)
    assert "runs/svg_lp-random/reports/showcase/v00002.png" in sources and "showcase/v00001.png" in sources
    # the random-split runs on v00002 and ecsm-unseen on v00001, each in the image's alt text and its caption
    assert page.read_text().count("; trained on this video)") == 3 * 2
    # each image's rows are named beside it, top down: the truth's above the task's cards, the imagined ones on each
    assert page.read_text().count('<div class="rows"><span>along the true plan</span>'
                                  "<span>along its planner's plan</span></div><img class=\"imagined\" ") == 2 * 3
    assert page.read_text().count('<div class="rows"><span>ground truth</span></div><img class="truth" ') == 2
    assert page.read_text().count('<figure class="run" data-model="svg_lp" data-split="random">') == 2
    assert re.findall(r'<li><a href="#(v\d+)">', page.read_text()) == ["v00001", "v00002"]  # the contents
    for figure in ("fig3_qualitative.png", "fig4_seen_unseen.png", "fig5_keyframe_accuracy.png"):
        with Image.open(tmp_path / "reports" / figure) as image:
            assert image.size[0] > 500
    labels = [[label for label, _ in rows] for rows, _ in drawn]
    assert labels == [["ground truth", "See-PP (ECSM) (random split)", "SVG-LP (random split)"],  # Fig. 3
                      ["ground truth", "See-PP (ECSM) (unseen split)",
                       "See-PP (ECSM) (random split; trained on this video)"]]  # Fig. 4
    assert "v00001" in drawn[0][1][0] and "v00002" in drawn[1][1][0]  # each figure on its split's test video


def test_an_experiment_only_in_git_has_its_gallery_images_written_beside_the_page(tmp_path):
    png = (tmp_path / "a.png")
    Image.fromarray(np.zeros((24, 40, 3), dtype=np.uint8)).save(png)
    index = {"videos": [{"video_id": "v00009", "test_of": "random", "task": "Spell the word <B>", "word": "B",
                         "truth_plan": [], "planner_plan": None}]}
    files = {"reports/showcase/showcase.json": json.dumps(index).encode(),
             "reports/showcase/v00009.png": png.read_bytes()}
    run = Run("lucid-fern", NOPLAN, "experiment", files.get)
    text = gallery_html([run], tmp_path / "out" / "gallery.html")
    assert '<img class="imagined" src="gallery/lucid-fern/v00009.png"' in text and "Spell the word &lt;B&gt;" in text
    assert (tmp_path / "out" / "gallery" / "lucid-fern" / "v00009.png").read_bytes() == png.read_bytes()


def test_a_models_own_params_keep_no_other_models_run_out_of_the_tables():
    """video.copy is ecsm_copy's alone: a CSM run saved before it existed still shares the tables,
    while two ecsm_copy runs of other copy params do not."""
    from seepp.report.runs import shared_params

    old = yaml.safe_dump({"model": "csm", "split": "unseen", "video": {"nf": 8, "mode": "keyframe"}})
    workspace = {"model": "ecsm_copy", "split": "random", "video": {"nf": 8, "mode": "keyframe", "copy": {"width": 16}}}
    assert shared_params(old, "csm") == shared_params(yaml.safe_dump(workspace), "csm")
    wider = {**workspace, "video": {**workspace["video"], "copy": {"width": 32}}}
    assert shared_params(yaml.safe_dump(wider), "ecsm_copy") != shared_params(yaml.safe_dump(workspace), "ecsm_copy")
    assert shared_params(old, "csm") != shared_params(yaml.safe_dump({**workspace, "seed": 1}), "csm")
    held = {**workspace, "video": {**workspace["video"], "held_out": 16}}  # saved before held-out videos: still shared
    assert shared_params(old, "csm") == shared_params(yaml.safe_dump(held), "csm")


def test_a_dense_run_shares_the_tables_with_its_own_render_and_epochs_and_a_keyframe_run_does_not():
    """A dense run renders along the arm's path at its own frames per action and trains its own epochs: it still
    shares the tables with the keyframe workspace; a keyframe run that changed the same params does not."""
    from seepp.report.runs import shared_params

    workspace = {"model": "csm", "split": "random", "render": {"dense": False, "frames_per_action": 6},
                 "video": {"mode": "keyframe", "epochs": 7}}
    dense = {**workspace, "render": {"dense": True, "frames_per_action": 4}, "video": {"mode": "dense", "epochs": 2}}
    assert shared_params(yaml.safe_dump(dense), "csm", "dense") == shared_params(yaml.safe_dump(workspace), "csm", "dense")
    fewer = {**workspace, "video": {"mode": "keyframe", "epochs": 2}}
    assert shared_params(yaml.safe_dump(fewer), "csm", "keyframe") != shared_params(yaml.safe_dump(workspace), "csm",
                                                                                    "keyframe")
    denser = {**dense, "render": {"dense": True, "frames_per_action": 4, "image_size": 64}}  # not a dense run's own
    assert shared_params(yaml.safe_dump(denser), "csm", "dense") != shared_params(yaml.safe_dump(workspace), "csm",
                                                                                  "dense")


def test_wilson_intervals_stay_inside_0_to_100_and_match_a_known_value():
    from seepp.report.tables import wilson

    assert wilson(844, 864) == (96.45, 98.5)  # ecsm_copy's final keyframe, random split
    assert wilson(0, 8) == (0.0, 32.44) and wilson(8, 8) == (67.56, 100.0)
    assert wilson(0, 0) is None


def test_exps_prints_every_runs_headline_in_a_terminal_width(tmp_path):
    """`seepp exps`: the workspace and a saved run, one row each, their headline numbers from their files."""
    import os
    import sys

    from seepp.report.runs import headline

    spell = _spell({"free_plan": 2, "imagined_k4": 4, "imagined_k8": 7}, 9, 12)
    files = {"metrics/train.json": json.dumps({"train_videos": 530, "held_out": {"videos": 16, "rollout_mse": 0.004,
                                                                                  "copy_initial_mse": 0.006}}).encode(),
             "metrics/spell.json": json.dumps(spell).encode()}
    row = headline(Run("workspace", NOW, read=files.get))
    assert row == {"run": "workspace", "source": "workspace", "model": "ecsm_copy", "split": "random",
                   "mode": "keyframe", "ssim": 0.81282, "copy_initial_ssim": 0.862, "final_letter": 50.0,
                   "judge_both": None, "ocr_both": 50.0, "train_videos": 530,
                   "held_out_imagined_mse": 0.004,
                   "held_out_copy_initial_mse": 0.006, "spelled_imagination_checked": 70.0, "spelled_free_plan": 20.0}
    judged = headline(Run("workspace", JUDGED, read=files.get))  # the judge's final board leads, the OCR's beside it
    assert (judged["judge_both"], judged["ocr_both"]) == (75.0, 50.0)
    for folder, video in ((tmp_path, NOW), (tmp_path / "reports" / "runs" / "csm-unseen",
                                             {**VIDEO, "model": "csm", "split": "unseen"})):
        (folder / "metrics").mkdir(parents=True)
        (folder / "metrics" / "video.json").write_text(json.dumps(video))
        (folder / "params.yaml").write_text("seed: 0\n")
    (tmp_path / "metrics" / "spell.json").write_text(json.dumps(spell))
    def shown(columns: int) -> str:
        result = subprocess.run([sys.executable, "-m", "seepp.cli", "exps"], cwd=tmp_path, capture_output=True,
                                text=True, env={**os.environ, "COLUMNS": str(columns)}, timeout=120)
        assert result.returncode == 0, result.stderr
        assert max(map(len, result.stdout.splitlines())) <= columns  # plain text, nothing cut to an ellipsis
        return result.stdout

    wide = shown(140)  # a row a line, the imagination-checked (the free plan alone) in the last column
    assert re.search(r"\nworkspace +ecsm_copy +random +0\.813 \(0\.862\) .* 70\.0 \(20\.0\)\n", wide)
    assert re.search(r"\ncsm-unseen +csm +unseen ", wide)
    narrow = shown(80)  # a block a run: its name, then a line per column
    assert "\nrun: workspace\n" in narrow and "\nrun: csm-unseen\n" in narrow
    assert re.search(r"\n  SSIM +0\.813 \(0\.862\)\n", narrow) and re.search(r"\n  spelled % +70\.0 \(20\.0\)\n", narrow)
    listed = json.loads(subprocess.run([sys.executable, "-m", "seepp.cli", "exps", "--json"], cwd=tmp_path,
                                       capture_output=True, text=True, timeout=120).stdout)
    assert [r["run"] for r in listed] == ["workspace", "csm-unseen"]


def test_metric_files_hold_numbers_and_their_sidecars_the_words(tmp_path):
    """write_metrics: DVC's file gets the numbers (the headline first, "n/a" as null), the sidecar the
    words, and reading both gives the tree back."""
    from seepp.core.files import about_path, read_metrics, write_metrics

    tree = {"model": "csm", "image_vs_truth": {"mean_over_samples": {"ssim": 0.8, "lpips": "n/a"},
                                               "how": {"ssim": "scikit-image"}},
            "per_keyframe": [{"keyframe": 1, "letter": 50.0}], "pipelines": {"free": {"per_keyframe": "n/a: none"}},
            "ocr_vs_plan": {"accuracy": 97.5}, "valid": True}
    path = tmp_path / "video.json"
    write_metrics(path, tree, first=("ocr_vs_plan",))
    numbers, about = json.loads(path.read_text()), json.loads(about_path(path).read_text())
    assert list(numbers) == ["ocr_vs_plan", "image_vs_truth", "per_keyframe", "valid"]
    assert numbers["image_vs_truth"] == {"mean_over_samples": {"ssim": 0.8, "lpips": None}}
    assert about == {"model": "csm", "image_vs_truth": {"how": {"ssim": "scikit-image"}},
                     "pipelines": {"free": {"per_keyframe": "n/a: none"}}}
    tree["image_vs_truth"]["mean_over_samples"]["lpips"] = None
    assert read_metrics(path) == tree


def test_the_committed_metric_files_hold_numbers_only():
    """What DVC reads as numbers: the headline, the only file `dvc metrics show` reads, and every detailed
    file (an output with its sidecar): no prose, hash or name among the numbers."""
    import yaml

    from seepp.core.files import about_path
    from seepp.core.numbers import flatten
    from seepp.experiments.gate import metric_files

    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    declared = [next(iter(entry)) for stage in stages.values() for entry in stage.get("metrics", [])]
    assert declared == ["metrics/headline.json"]
    assert len(metric_files(REPO)) >= 9
    for name in metric_files(REPO) + declared:
        leaves = flatten(json.loads((REPO / name).read_text()), into_lists=True)
        words = {key: value for key, value in leaves.items() if isinstance(value, str)}
        assert not words, f"{name} holds words: {words}"
        assert (REPO / about_path(name)).is_file() != (name in declared)  # the headline: numbers only


def test_the_headline_is_each_number_where_its_stage_wrote_it_and_dvc_prints_it_in_a_line(tmp_path):
    """metrics/headline.json from the detailed files (the largest K's imagination check; null where a stage
    wrote nothing), and the committed one as `dvc metrics show` prints it: one row, within 120 columns."""
    import shutil

    from seepp.report.headline import HEADLINE, headline

    (tmp_path / "metrics").mkdir()
    for name in ("video.json", "planner.json"):
        shutil.copy(REPO / "metrics" / name, tmp_path / "metrics" / name)
    (tmp_path / "metrics" / "spell.json").write_text(json.dumps({"success": {
        "free_plan": {"success": 90.0}, "imagined_k4": {"success": 91.0}, "imagined_k16": {"success": 93.5},
        "symbolic_k16": {"success": 99.0}}}))
    video = json.loads((REPO / "metrics" / "video.json").read_text())
    read = headline(tmp_path)
    assert read == {"board_judge": video["ocr_vs_plan"]["final_board"]["by_judge"]["both"],
                    "board_ceiling": video["readers"]["ground_truth_final"]["by_judge"]["both"],
                    "loop_imagined": 93.5, "loop_free": 90.0,
                    "planner_task": json.loads((REPO / "metrics" / "planner.json").read_text())["free"]["test_words"][
                        "task_success"],
                    "ssim": video["image_vs_truth"]["mean_over_samples"]["ssim"],
                    "ssim_copy": video["copy_initial"]["image_vs_truth"]["mean_over_samples"]["ssim"]}
    (tmp_path / "metrics" / "spell.json").unlink()
    assert headline(tmp_path)["loop_free"] is None and headline(tmp_path)["loop_imagined"] is None

    shown = subprocess.run(["dvc", "metrics", "show"], cwd=REPO, capture_output=True, text=True, check=True).stdout
    lines = shown.strip().splitlines()
    assert len(lines) == 2 and lines[1].startswith("metrics/headline.json")
    assert set(lines[0].split()) == {"Path", *HEADLINE} and max(map(len, lines)) <= 120
    assert json.loads((REPO / "metrics" / "headline.json").read_text()) == headline(REPO)  # as the report wrote it


def test_model_against_model_is_a_paired_bootstrap_over_the_videos_both_scored():
    from seepp.report.paired_table import paired_table

    def per_video(hits):
        return json.dumps({"videos": [{"video_id": f"v{i:05d}", "judge": {"hits": h, "slots": 8}}
                                      for i, h in enumerate(hits)]}).encode()

    better = {"metrics/video_per_video.json": per_video([8, 7, 8, 8, 6, 8, 7, 8] * 5)}
    worse = {"metrics/video_per_video.json": per_video([2, 1, 0, 3, 1, 0, 2, 1] * 5 + [8])}  # one video more
    runs = [Run("workspace", JUDGED, read=better.get), Run("ecsm-random", VIDEO, "saved", read=worse.get)]
    lines = paired_table(runs).splitlines()
    assert len(lines) == 3 and lines[2].startswith(
        "| random | See-PP copy (ECSM + copy head) (workspace) | See-PP (ECSM) (ecsm-random) | 40 | +78.12 [")  # 93.75 % against 15.62 %
    assert lines[2].endswith("| 0.0002 | first better |")  # no draw on the far side: (0 + 1) / 10001, twice, not 0
    assert paired_table(runs[:1]) is None  # one judged run per split: nothing to compare
    unjudged = [Run("workspace", JUDGED, read=better.get), Run("ecsm-random", VIDEO, "saved")]
    assert paired_table(unjudged) is None  # a run evaluated before the per-video records


def test_the_failure_page_shows_each_lost_scene_and_worst_board_with_what_was_read(ci_dataset, tmp_path):
    """The pictures the spell and evaluate stages write, from rendered frames: the page holds one figure per
    lost scene and per worst board, each image beside it on disk, with why it failed and what was read."""
    from seepp.core.grammar import Obj
    from seepp.core.paths import LOST_SCENES_DIR, WORST_BOARDS_DIR
    from seepp.data.manifest import read_frames, read_videos
    from seepp.evaluation.failures import write_lost_scenes, write_worst_boards
    from seepp.report.failures import failures_html
    from seepp.video.data import read_sequences

    videos = read_videos(ci_dataset).to_pylist()[:3]
    frames = read_frames(ci_dataset)
    first = [video[0].permute(1, 2, 0).numpy() for video in read_sequences(frames, videos, "keyframe").frames]
    lost = [{"video_id": v["video_id"], "word": v["word"], "sample_seed": 7, "why": "no plan accepted", "seen": ["red A"],
             "objects": ["red A", "blue B"], "plans": ["put the red A in the first slot"], "accepted": False,
             "imagined_read": ["A... (red, -, -, -)"], "initial": f, "imagined": [f], "pybullet": None}
            for v, f in zip(videos[:2], first)]
    read = {"board": [{"letter": "Q", "color": "red"}, None, None, None], "word": "Q..."}
    worst = [{"video_id": videos[2]["video_id"], "word": videos[2]["word"], "task": videos[2]["task"],
              "plan": list(videos[2]["plan"]), "read": read, "hits": 1, "slots": 8, "truth": first[2],
              "imagined": first[2]}]
    write_lost_scenes(lost, tmp_path / LOST_SCENES_DIR, "ecsm_copy", "random", 8)
    write_worst_boards(worst, tmp_path / WORST_BOARDS_DIR, "ecsm_copy", "random", "judge")
    page = tmp_path / "reports" / "failures.html"
    text = failures_html(tmp_path, page)
    sources = re.findall(r'<img src="([^"]+)"', text)
    assert len(sources) == 3 and all((page.parent / source).is_file() for source in sources)
    assert "Lost loop scenes: 2" in text and "Worst imagined boards: 1" in text and "red Q, -, -, -" in text
    assert f"--scene {videos[0]['video_id']} --sample-seed 7 --k 8" in text and "1 of 8" in text
    assert Obj("red", "A").concept in text
    empty = failures_html(tmp_path / "nothing", tmp_path / "nothing" / "reports" / "failures.html")
    assert "run `dvc repro spell`" in empty and "run `dvc repro evaluate`" in empty


def test_runs_of_other_training_seeds_leave_the_tables_and_make_the_seeds_table(tmp_path):
    """A saved run at train_seed 1 and one at 2 beside the workspace's (the pipeline's seed): the main tables
    keep the workspace's row alone, the seeds table gives each draw's judge reading and planner numbers with
    their mean and range; a seed run of a model trained once more is no row there."""
    judged = copy.deepcopy(JUDGED)
    judged["ocr_vs_plan"]["final_board"]["by_judge"]["both"] = 96.0
    subprocess.run(["git", "init", "-q"], cwd=tmp_path, check=True)
    _run_folder(tmp_path, judged, {**PARAMS, "model": "ecsm_copy", "train_seed": None})
    (tmp_path / "metrics" / "planner.json").write_text(json.dumps(PLANNER))
    for seed, both, task in ((1, 98.0, 90.0), (2, 97.0, 92.0)):
        run = copy.deepcopy(judged)
        run["ocr_vs_plan"]["final_board"]["by_judge"]["both"] = both
        folder = tmp_path / "reports" / "runs" / f"ecsm_copy-random-seed{seed}"
        _run_folder(folder, run, {**PARAMS, "model": "ecsm_copy", "train_seed": seed})
        planner = copy.deepcopy(PLANNER)
        planner["free"]["test_words"]["task_success"] = task
        (folder / "metrics" / "planner.json").write_text(json.dumps(planner))
    _run_folder(tmp_path / "reports" / "runs" / "ecsm-random-seed1", VIDEO, {**PARAMS, "train_seed": 1})
    write_report(tmp_path, tmp_path / "metrics" / "tables.md", tmp_path / "reports")
    tables = (tmp_path / "metrics" / "tables.md").read_text()
    main, seeds = tables.split("## Across training seeds")
    assert "seed1" not in main and "seed2" not in main
    (row,) = [line for line in seeds.splitlines() if line.startswith("| See-PP copy")]
    assert "| random | keyframe | the seed, 1, 2 |" in row
    assert "96.00 / 98.00 / 97.00: mean 97.00, range 96.00-98.00" in row
    assert "94.44 / 90.00 / 92.00: mean 92.15, range 90.00-94.44" in row
    assert "See-PP (ECSM) |" not in seeds


def test_a_variant_of_ecsm_copy_is_a_row_of_its_own_in_the_tables_and_stays_out_of_the_figures(tmp_path):
    """The workspace's ecsm_copy and a saved strict zero-shot variant of it (video.copy.hidden_letters): Table II
    holds both rows, the variant labelled with what its prior never showed and its own judge reading; the
    gallery shows the model as it is alone."""
    judged = copy.deepcopy(JUDGED)
    subprocess.run(["git", "init", "-q"], cwd=tmp_path, check=True)
    ecsm_copy = {**PARAMS, "model": "ecsm_copy", "video": {"mode": "keyframe", "copy": {"hidden_letters": []}}}
    _run_folder(tmp_path, judged, ecsm_copy)
    strict = copy.deepcopy(judged)
    strict["ocr_vs_plan"]["final_board"]["by_judge"]["both"] = 81.25
    hidden = {**ecsm_copy, "video": {"mode": "keyframe", "copy": {"hidden_letters": ["F", "J", "Q", "X"]}}}
    _run_folder(tmp_path / "reports" / "runs" / "ecsm_copy-random-no_unseen_glyphs", strict, hidden,
                showcase=("v00009",))
    write_report(tmp_path, tmp_path / "metrics" / "tables.md", tmp_path / "reports")
    tables = (tmp_path / "metrics" / "tables.md").read_text()
    table_ii = tables.split("## Table II")[1].split("## Table III")[0]
    rows = [line for line in table_ii.splitlines() if line.startswith("| See-PP copy")]
    assert [row.split(" | ")[3] for row in rows][:1] == ["workspace"]
    (strict_row,) = [row for row in rows if "ecsm_copy-random-no_unseen_glyphs | constrained, true objects" in row]
    assert strict_row.startswith("| See-PP copy (ECSM + copy head): no F, J, Q, X in its prior | random |")
    assert "| 81.25 [" in strict_row
    assert "v00009" not in (tmp_path / "reports" / "gallery.html").read_text()
