"""`seepp ablate`'s pieces (the experiments it queues, the runs it saves from their git refs) and CI's gate."""

import hashlib
import json
import subprocess
import sys

import pytest

from seepp.core.errors import SeeppError
from seepp.experiments.ablation import combinations, restore_runs, run_queue, save_run
from seepp.report.runs import experiment_refs

from .conftest import REPO


def test_every_model_on_every_split_named_by_both():
    runs = combinations(["csm", "ecsm"], ["random", "unseen"], ["keyframe", "dense"])
    assert [name for name, _ in runs][:3] == ["csm-random", "csm-random-dense", "csm-unseen"] and len(runs) == 8
    assert runs[1][1] == ["-S", "model=csm", "-S", "split=random", "-S", "video.mode=dense", "-S", "render.dense=true",
                          "-S", "train_seed=null"]
    assert runs[0][1] == ["-S", "model=csm", "-S", "split=random", "-S", "video.mode=keyframe", "-S", "train_seed=null"]
    seeded = combinations(["ecsm_copy"], ["random"], ["keyframe"], [1, 2])
    assert [(name, arguments[-1]) for name, arguments in seeded] == [("ecsm_copy-random-seed1", "train_seed=1"),
                                                                     ("ecsm_copy-random-seed2", "train_seed=2")]
    with pytest.raises(SeeppError, match="unknown model gpt4"):
        combinations(["gpt4"], ["random"], ["keyframe"])


def test_ecsm_copys_variants_are_runs_of_their_own_setting_what_they_train_without():
    runs = combinations(["ecsm_copy"], ["unseen"], ["keyframe"], [None], [None, "no_unseen_glyphs", "other_fonts"],
                        ("F", "J", "Q", "Z"))
    assert [name for name, _ in runs] == ["ecsm_copy-unseen", "ecsm_copy-unseen-no_unseen_glyphs",
                                          "ecsm_copy-unseen-other_fonts"]
    assert runs[0][1][-2:] == ["-S", "train_seed=null"]  # the model as it is sets nothing more
    assert runs[1][1][-2:] == ["-S", "video.copy.hidden_letters=[F,J,Q,Z]"]  # the workspace's unseen letters
    assert runs[2][1][-2:] == ["-S", "video.copy.prior_fonts=other"]
    with pytest.raises(SeeppError, match="--variants are ecsm_copy's"):
        combinations(["csm", "ecsm_copy"], ["unseen"], ["keyframe"], [None], ["other_fonts"])
    with pytest.raises(SeeppError, match="unknown variant strict; choose from no_unseen_glyphs, other_fonts"):
        combinations(["ecsm_copy"], ["unseen"], ["keyframe"], [None], ["strict"])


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


@pytest.mark.slow
def test_saved_runs_come_back_as_dvc_experiments_of_head_with_their_own_results_only(tmp_path, git):
    """A fresh clone has reports/runs/ but no experiment refs: restored, `dvc exp show` lists each saved run with
    its params and headline (computed from its files), and nothing of HEAD's results passes for the run's."""
    (tmp_path / "dvc.yaml").write_text("stages:\n  evaluate:\n    cmd: 'true'\n    outs:\n"
                                       "      - metrics/train_loss.json:\n          cache: false\n"
                                       "    metrics:\n      - metrics/headline.json:\n          cache: false\n")
    files = {"params.yaml": "model: ecsm_copy\n", "metrics/headline.json": '{"ssim": 0.95}',
             "metrics/train_loss.json": "[]",  # HEAD's curve: not the saved run's
             "reports/runs/csm-random/params.yaml": "model: csm\n",
             "reports/runs/csm-random/metrics/video.json": json.dumps(
                 {"model": "csm", "image_vs_truth": {"mean_over_samples": {"ssim": 0.83}}}),
             "reports/runs/csm-random/saved_from.json": '{"commit": "0b695bf", "baseline_commit": "45f342e"}'}
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    subprocess.run(["dvc", "init", "-q"], cwd=tmp_path, check=True)
    git("add", "-A")
    git("commit", "-qm", "head")
    head = git("rev-parse", "HEAD")

    assert restore_runs(tmp_path, print) == ["csm-random"]
    ref = f"refs/exps/{head[:2]}/{head[2:]}/csm-random"
    assert git("rev-parse", f"{ref}^") == head and git("status", "--porcelain") == ""  # the clone as it was
    shown = set(git("ls-tree", "-r", "--name-only", ref).split("\n"))
    assert {"params.yaml", "metrics/video.json", "metrics/headline.json"} <= shown
    assert "metrics/train_loss.json" not in shown and "saved_from.json" not in shown
    assert "0b695bf" in git("log", "-1", "--format=%B", ref)
    listed = json.loads(subprocess.run(["dvc", "exp", "show", "--json"], cwd=tmp_path, capture_output=True,
                                       text=True, check=True).stdout)
    (baseline,) = [row for row in listed if row["rev"] == head]
    data = {exp["name"]: exp["revs"][0]["data"] for exp in baseline["experiments"]}["csm-random"]
    assert data["params"]["params.yaml"]["data"]["model"] == "csm"
    assert data["metrics"]["metrics/headline.json"]["data"]["ssim"] == 0.83
    assert restore_runs(tmp_path, print) == []  # already an experiment of HEAD


def test_queueing_refuses_untracked_files_the_experiments_would_run_without(tmp_path, git):
    (tmp_path / ".gitignore").write_text("models/\n")
    (tmp_path / "params.yaml").write_text("model: csm\n")
    git("add", ".")
    git("commit", "-qm", "the baseline")
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "weights.pt").write_bytes(b"ignored: DVC's to carry")
    (tmp_path / "params.yaml").write_text("model: ecsm\n")  # a tracked change: the queue carries it
    (tmp_path / "metrics").mkdir()
    (tmp_path / "metrics" / "video.about.json").write_text("{}")  # a saved run's half the queue would drop
    echoed = []
    with pytest.raises(SeeppError, match=r"1 untracked file\(s\) .*\(metrics/video.about.json\): commit or remove"):
        run_queue(tmp_path, [("csm-random", ["-S", "model=csm"])], [], 1, echoed.append)
    assert echoed == []  # nothing queued


def test_experiments_run_at_once_share_the_cores_between_their_torch_threads(tmp_path, git, monkeypatch):
    """Eight experiments at once on 8 cores: the queue's workers (`dvc exp run --run-all`'s children) get one torch
    thread each, and torch takes them; one at a time, or a count the user set, is left alone."""
    import os

    (tmp_path / "params.yaml").write_text("model: csm\n")
    git("add", ".")
    git("commit", "-qm", "the baseline")
    bin_dir = tmp_path.parent / "bin"
    bin_dir.mkdir()
    threads_file = tmp_path.parent / "threads"
    (bin_dir / "dvc").write_text(f"#!/bin/sh\n{sys.executable} -c 'import torch; print(torch.get_num_threads())' "
                                 f">> {threads_file}\n")
    (bin_dir / "dvc").chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}:{os.environ['PATH']}")
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(8)))
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)

    def threads(jobs):  # torch's threads in the queueing call, then in the queue's run
        run_queue(tmp_path, [("csm-random", ["-S", "model=csm"])], [], jobs, print)
        return threads_file.read_text().split()[-2:]

    unshared = threads(1)[0]  # this machine's cores, as torch counts them (it takes no more than those)
    assert threads(1) == [unshared, unshared] and threads(8) == [unshared, "1"]
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert threads(2) == ["1", "1"]  # not 8 // 2


def test_the_gate_diffs_against_the_baseline_and_holds_each_rule(tmp_path):
    from seepp.experiments.gate import check, moved_summary, write_baseline

    def git(*args):
        subprocess.run(["git", "-c", "user.email=t@t", "-c", "user.name=t", *args], cwd=tmp_path, check=True,
                       capture_output=True)

    def write(name, value):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(value if isinstance(value, str) else json.dumps(value))

    # the detailed metric files: outputs beside their sidecars (the headline, dvc's only `metrics`, is not read)
    write("dvc.yaml", "stages:\n  planner:\n    cmd: x\n    deps: [stages/x.py]\n    params: [seed]\n"
                      "    outs:\n      - metrics/planner.json:\n          cache: false\n"
                      "      - metrics/planner.about.json:\n          cache: false\n"
                      "  evaluate:\n    cmd: y\n    outs: [metrics/video.json, metrics/video.about.json, metrics/other.json]\n"
                      "    metrics: [metrics/headline.json]\n")
    write("stages/x.py", "print('x')\n")
    write("params.yaml", "seed: 0\n")
    md5 = hashlib.md5(b"print('x')\n").hexdigest()
    write("dvc.lock", f"schema: '2.0'\nstages:\n  planner:\n    cmd: x\n    deps:\n    - path: stages/x.py\n"
                      f"      md5: {md5}\n    params:\n      params.yaml:\n        seed: 0\n  evaluate:\n    cmd: y\n")
    good = {"metrics/planner.json": {"constrained": {"task_success": 100.0, "words": 2}, "split": "random",
                                     "hash": "abc", "seconds": 3.0},
            "metrics/video.json": {"final_frame_letter": {"accuracy": 4.17}, "per_keyframe": [{"letter": 1.5}],
                                   "loss": {"first": 2.0, "final": 1.0}, "ok": True}}
    for name, value in good.items():
        write(name, value)
    git("init", "-q")
    git("add", ".")
    git("commit", "-qm", "committed results")
    baseline = write_baseline(tmp_path, tmp_path / "baseline.json")
    assert baseline["metrics"]["metrics/video.json"] == {"final_frame_letter.accuracy": 4.17, "loss.first": 2.0,
                                                          "loss.final": 1.0, "per_keyframe.0.letter": 1.5}
    floors = tmp_path / "floors.yaml"
    floors.write_text("exact:\n  metrics/planner.json: [hash]\n"
                      "ci:\n  metrics/planner.json:\n    constrained.task_success: 100\n"
                      "  metrics/video.json:\n    loss.final: {below: loss.first, by: 0.25}\n"
                      "    per_keyframe.*.letter: {max: 2}\n"
                      "    per_keyframe.0.letter: {at_most: loss.final, margin: 0.5}\n"
                      "tolerance:\n  metrics/video.json:\n    final_frame_letter.accuracy: {drop: 1}\n"
                      "committed:\n  metrics/video.json:\n    final_frame_letter.accuracy: 3.85\n")
    assert check(tmp_path, tmp_path / "baseline.json", floors) == ([], [])

    # a worse run: each rule it breaks is a line; a timing that moved is not a change
    write("metrics/planner.json", {"constrained": {"task_success": 50.0, "words": 2}, "hash": "abd", "seconds": 9})
    write("metrics/video.json", {"final_frame_letter": {"accuracy": 2.0}, "per_keyframe": [{"letter": 2.5}],
                                 "loss": {"first": 2.0, "final": 1.9}})
    moved, broken = check(tmp_path, tmp_path / "baseline.json", floors)
    assert [(row["key"], row["change"]) for row in moved] == [
        ("constrained.task_success", -50.0), ("final_frame_letter.accuracy", -2.17), ("loss.final", 0.9),
        ("per_keyframe.0.letter", 1.0)]
    assert moved_summary(moved + [{"file": "metrics/video.json", "key": "new", "old": None, "new": 1, "change": None}]) \
        == ["metrics/planner.json: 1 moved; most: constrained.task_success 100.0 -> 50.0",
            "metrics/video.json: 3 moved, 1 appeared; most: loss.final 1.0 -> 1.9"]  # +90 %: the most, relative
    assert broken == [
        "this run: metrics/planner.json hash = 'abd', the baseline's is 'abc' (it must be equal: if the change is "
        "meant, `seepp check --update` in the same commit)",
        "this run: metrics/planner.json constrained.task_success = 50.0, below its floor 100",
        "this run: metrics/video.json loss.final = 1.9, not below loss.first = 2.0 by 25%",
        "this run: metrics/video.json per_keyframe.0.letter = 2.5, above its ceiling 2",
        "this run: metrics/video.json per_keyframe.0.letter = 2.5, above loss.final = 1.9 by more than its margin 0.5",
        "this run: metrics/video.json final_frame_letter.accuracy fell from 4.17 to 2.0, more than its tolerance 1"]

    # the ci run made in a scratch copy (./dev.sh test): its metrics are read there, the workspace's ignored
    scratch = tmp_path / "scratch"
    (scratch / "metrics").mkdir(parents=True)
    (scratch / "dvc.yaml").write_text((tmp_path / "dvc.yaml").read_text())
    for name, value in good.items():
        (scratch / name).write_text(json.dumps(value))
    assert check(tmp_path, tmp_path / "baseline.json", floors, run=scratch) == ([], [])
    with pytest.raises(SeeppError, match="no pipeline there"):
        check(tmp_path, tmp_path / "baseline.json", floors, run=tmp_path / "nowhere")

    # the committed results: their floors, and a dvc.lock that must match the committed code and params
    floors.write_text("committed:\n  metrics/video.json:\n    final_frame_letter.accuracy: 5\n    gone: 1\n")
    write("stages/x.py", "print('changed, never run')\n")
    write("params.yaml", "seed: 1\n")
    git("commit", "-qam", "code and params changed without re-running the stage")
    assert check(tmp_path, tmp_path / "baseline.json", floors)[1] == [
        "committed results (HEAD): metrics/video.json final_frame_letter.accuracy = 2.0, below its floor 5",
        "committed results (HEAD): metrics/video.json gone is missing (floor 1)",
        "committed dvc.lock: planner ran with another stages/x.py than the committed one",
        "committed dvc.lock: planner ran with seed = 0, params.yaml says 1"]
