"""`seepp ablate`'s pieces (the experiments it queues, the runs it saves from their git refs) and CI's gate."""

import json
import subprocess
import sys

import pytest

from seepp.core.errors import SeeppError
from seepp.experiments.ablation import combinations, save_run
from seepp.report.runs import experiment_refs

from .conftest import REPO


def test_every_model_on_every_split_named_by_both():
    runs = combinations(["csm", "ecsm"], ["random", "unseen"], ["keyframe", "dense"])
    assert [name for name, _ in runs][:3] == ["csm-random", "csm-random-dense", "csm-unseen"] and len(runs) == 8
    assert runs[1][1] == ["-S", "model=csm", "-S", "split=random", "-S", "video.mode=dense"]
    with pytest.raises(SeeppError, match="unknown model gpt4"):
        combinations(["gpt4"], ["random"], ["keyframe"])


@pytest.mark.slow
def test_a_bad_model_is_one_line_and_exit_2():
    result = subprocess.run([sys.executable, "-m", "seepp.cli", "ablate", "--models", "csm,nope"], cwd=REPO,
                            capture_output=True, text=True)
    assert result.returncode == 2 and result.stderr.strip().splitlines() == [
        "error: unknown model nope; choose from svg_lp, csm, ecsm, ecsm_noplan, ecsm_copy"]


def test_a_saved_run_is_its_experiments_files_at_its_commit(tmp_path, git):
    (tmp_path / "metrics").mkdir()
    (tmp_path / "reports" / "showcase").mkdir(parents=True)
    (tmp_path / "metrics" / "video.json").write_text('{"model": "csm"}')
    (tmp_path / "metrics" / "ocr.json").write_text("{}")  # not a run's own: shared by every run
    (tmp_path / "reports" / "showcase" / "v00001.png").write_bytes(b"\x89PNG not really")
    (tmp_path / "params.yaml").write_text("model: csm\n")
    git("add", ".")
    git("commit", "-qm", "the experiment")
    git("update-ref", "refs/exps/ab/cdef0123/csm-random", git("rev-parse", "HEAD"))
    (tmp_path / "metrics" / "video.json").write_text('{"model": "ecsm"}')  # the workspace moved on
    refs = experiment_refs(tmp_path)
    assert refs == {"csm-random": "refs/exps/ab/cdef0123/csm-random"}
    out = tmp_path / "reports" / "runs" / "csm-random"
    out.mkdir(parents=True)
    (out / "stale.json").write_text("{}")
    save_run(tmp_path, refs["csm-random"], out)
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()) == [
        "metrics/video.json", "params.yaml", "reports/showcase/v00001.png", "saved_from.json"]
    origin = json.loads((out / "saved_from.json").read_text())
    assert origin["experiment"] == "csm-random" and origin["commit"] == git("rev-parse", "HEAD")
    assert origin["baseline_commit"] is None  # the experiment commit is the root here
    assert (out / "metrics" / "video.json").read_text() == '{"model": "csm"}'
    assert (out / "reports" / "showcase" / "v00001.png").read_bytes() == b"\x89PNG not really"
    git("rm", "-qf", "metrics/video.json")
    git("commit", "-qm", "an experiment that stopped before evaluate")
    with pytest.raises(SeeppError, match="never evaluated"):
        save_run(tmp_path, git("rev-parse", "HEAD"), out)
    assert (out / "metrics" / "video.json").is_file()  # the saved run is kept


def test_the_gate_diffs_against_the_baseline_and_holds_each_floor(tmp_path):
    from seepp.experiments.gate import check, write_baseline

    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    (tmp_path / "dvc.yaml").write_text("stages:\n  planner:\n    cmd: x\n    metrics:\n      - metrics/planner.json:\n"
                                       "          cache: false\n  evaluate:\n    cmd: y\n    metrics:\n"
                                       "      - metrics/video.json\n")
    (tmp_path / "metrics").mkdir()
    planner = tmp_path / "metrics" / "planner.json"
    planner.write_text(json.dumps({"constrained": {"task_success": 100.0, "words": 2}, "split": "random"}))
    (tmp_path / "metrics" / "video.json").write_text(json.dumps({"final_frame_letter": {"accuracy": 4.17},
                                                                 "per_keyframe": [{"letter": 1.5}], "ok": True}))
    git("init", "-q")
    git("-c", "user.email=t@t", "-c", "user.name=t", "commit", "-q", "--allow-empty", "-m", "base")
    git("add", ".")
    git("-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "committed results")
    baseline = write_baseline(tmp_path, tmp_path / "baseline.json")
    assert baseline["metrics"]["metrics/video.json"] == {"final_frame_letter.accuracy": 4.17,
                                                          "per_keyframe.0.letter": 1.5}
    floors = tmp_path / "floors.yaml"
    floors.write_text("ci:\n  metrics/planner.json:\n    constrained.task_success: 100\n"
                      "committed:\n  metrics/video.json:\n    final_frame_letter.accuracy: 3.85\n")
    assert check(tmp_path, tmp_path / "baseline.json", floors) == ([], [])

    planner.write_text(json.dumps({"constrained": {"task_success": 50.0, "words": 2}}))  # a worse run
    moved, broken = check(tmp_path, tmp_path / "baseline.json", floors)
    assert moved == [{"file": "metrics/planner.json", "key": "constrained.task_success", "old": 100.0, "new": 50.0,
                      "change": -50.0}]
    assert broken == ["this run: metrics/planner.json constrained.task_success = 50.0, below its floor 100"]
    floors.write_text("committed:\n  metrics/video.json:\n    final_frame_letter.accuracy: 5\n    gone: 1\n")
    assert check(tmp_path, tmp_path / "baseline.json", floors)[1] == [
        "committed results (HEAD): metrics/video.json final_frame_letter.accuracy = 4.17, below its floor 5",
        "committed results (HEAD): metrics/video.json gone is missing (floor 1)"]
