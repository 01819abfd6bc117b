"""The report's tables, built from fixed metric files and from a git repository with a DVC experiment ref."""

import copy
import json
import subprocess

from seepp.evaluate.report import (PAPER_TABLE_II, Run, gather_runs, keyframe_figure, table_one, table_two,
                                  tables_markdown)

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
PLANNER = {"split": "random", "paper": {"action_success": 93.72, "task_success": 86.99}, **{
    decoding: {"test_words": {"action_success": a, "task_success": t}, "novel_test_words": {"task_success": n},
               "simulator_spelled": s} for decoding, a, t, n, s in (("free", 96.76, 94.44, 94.29, 3.7),
                                                                     ("constrained", 100.0, 100.0, 100.0, 100.0))}}


def test_table_one_rows_and_the_paper():
    lines = table_one([Run("workspace", VIDEO)]).splitlines()
    assert lines[2] == ("| See-PP (ECSM) | random | keyframe | workspace | 0.00507 (0.00505) | 23.24 (23.26) | "
                        "0.813 (0.813) | n/a (n/a) | 7.93 (7.94) | n/a |")
    paper = ("| See-PP (ECSM), the paper | random | keyframe | published | 0.027 | 63.865 | 0.997 | 0.096 "
             "| n/a | 72.91 |")
    assert paper in lines
    assert len(lines) == 2 + 1 + 4


def test_table_two_final_keyframe_or_word_letters():
    lines = table_two([Run("exp-a", NOPLAN), Run("workspace", VIDEO)]).splitlines()
    assert lines[2] == "| See-PP (ECSM) | random | keyframe | workspace | 34.00 | 9.00 | 5.00 |"  # keyframe 4
    assert lines[3] == "| SVG-LP | random | keyframe | exp-a | n/a | 1.50 | n/a |"
    assert f"| {PAPER_TABLE_II['ecsm']['color']:.3f}" in "\n".join(lines)


def test_one_row_per_model_split_and_mode_the_workspace_first():
    older = copy.deepcopy(VIDEO)
    older["image_vs_truth"]["mean_over_samples"]["ssim"] = 0.5
    text = table_one([Run("exp-old", older), Run("workspace", VIDEO)])
    assert "exp-old" not in text and text.count("| See-PP (ECSM) | random |") == 1
    unseen = {**copy.deepcopy(VIDEO), "split": "unseen"}
    assert table_one([Run("workspace", VIDEO), Run("exp-unseen", unseen)]).count("| See-PP (ECSM) | ") == 2


def test_markdown_has_every_table():
    text = tables_markdown([Run("workspace", VIDEO)], PLANNER)
    assert text.count("\n| model |") == 2 and "| See-PP, constrained decoding (random split) | 100.0 |" in text
    assert "*Each cell:" in text and "*The planner plans" in text


def test_experiments_are_read_from_their_git_refs(tmp_path):
    def git(*args):
        return subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True, text=True).stdout.strip()

    git("init", "-q")
    git("config", "user.email", "t@t")
    git("config", "user.name", "t")
    (tmp_path / "metrics").mkdir()
    (tmp_path / "metrics" / "video.json").write_text(json.dumps(NOPLAN))
    git("add", ".")
    git("commit", "-qm", "an experiment's commit")
    git("update-ref", "refs/exps/ab/cdef0123/lucid-fern", git("rev-parse", "HEAD"))
    git("update-ref", "refs/exps/celery/stash", git("rev-parse", "HEAD"))  # DVC's queue: not an experiment
    (tmp_path / "metrics" / "video.json").write_text(json.dumps(VIDEO))  # the workspace moved on
    runs = gather_runs(tmp_path, "metrics/video.json")
    assert [(r.name, r.video["model"]) for r in runs] == [("workspace", "ecsm"), ("lucid-fern", "svg_lp")]


def test_keyframe_figure_draws_each_planned_run(tmp_path, monkeypatch):
    import matplotlib.axes
    from PIL import Image

    drawn = []
    plot = matplotlib.axes.Axes.plot
    monkeypatch.setattr(matplotlib.axes.Axes, "plot",
                        lambda self, *a, **k: drawn.append(k["label"]) or plot(self, *a, **k))
    unseen = {**copy.deepcopy(VIDEO), "split": "unseen"}
    keyframe_figure([Run("workspace", VIDEO), Run("exp", unseen), Run("exp2", NOPLAN)], tmp_path / "fig.png")
    assert drawn == ["See-PP (ECSM), random", "See-PP (ECSM), unseen"] * 3  # 3 panels; SVG-LP has no plan
    with Image.open(tmp_path / "fig.png") as image:
        assert image.size == (1000, 320)
