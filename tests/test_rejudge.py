"""A saved run is read again by a new judge without retraining (issue 43, item 9): `seepp bundle` keeps its
own models in remote/, `rejudge_run` puts them back beside this clone's readers and re-runs only the
reading stages. On a pipeline of the real stage names, params and DVC, whose stages are small scripts: a
test of the mechanics (which bytes meet which), in seconds, not of the models."""

import json
import os
import shutil
import subprocess
import sys

import pytest
import yaml

from seepp.core.errors import SeeppError
from seepp.experiments.ablation import RUN_FILES
from seepp.experiments.bundle import bundle
from seepp.experiments.rejudge import rejudge_run
from tests.conftest import REPO

pytestmark = pytest.mark.slow  # DVC runs a pipeline several times

STAGE = '''import json, os, sys, yaml
from pathlib import Path
name, params = sys.argv[1], yaml.safe_load(open("params.yaml"))
def put(path, text):
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(text)
def get(path):
    return Path(path).read_text()
if name in ("planner_train", "train"):  # a training: logged outside the workspace, so the test sees every one
    with open(os.environ["TRAINED_LOG"], "a") as log:
        log.write(f"{name} {params['model']}\\n")
if name == "params": put("data/params.checked", "checked")
if name == "manifest": put("data/manifests/videos.parquet", "videos")
if name == "ocr": put("models/ocr/w", "ocr")
if name == "judge": put("models/judge/w", "judge " + get("judge_version.txt"))
if name == "planner_train": put("models/planner/w", "planner " + params["split"])
if name == "text_encoder": put("models/text_encoder/w", "text")
if name == "train": put("models/video/w", "video of " + params["model"])
read = {"model": params["model"], "split": params["split"], "video": get("models/video/w") if name in ("evaluate", "spell") else None,
        "judge": get("models/judge/w") if name in ("evaluate", "spell") else None}
if name == "planner_eval": put("metrics/planner.json", json.dumps({"planner": get("models/planner/w")}))
if name == "evaluate": put("metrics/video.json", json.dumps(read))
if name == "spell": put("metrics/spell.json", json.dumps(read))
if name == "report": put("metrics/tables.md", "tables")
'''

DEPS = {"params": [], "manifest": ["data/params.checked"], "ocr": ["data/manifests"],
        "judge": ["data/params.checked", "judge_version.txt"], "planner_train": ["data/manifests"],
        "planner_eval": ["models/planner"], "text_encoder": ["data/manifests"],
        "train": ["data/manifests", "models/text_encoder"],
        "evaluate": ["data/manifests", "models/video", "models/ocr", "models/judge", "models/planner", "models/text_encoder"],
        "spell": ["data/manifests", "models/video", "models/ocr", "models/judge", "models/planner", "models/text_encoder"],
        "report": ["metrics/video.json", "metrics/spell.json"]}
OUTS = {"params": ["data/params.checked"], "manifest": ["data/manifests"], "ocr": ["models/ocr"],
        "judge": ["models/judge"], "planner_train": ["models/planner"], "text_encoder": ["models/text_encoder"],
        "train": ["models/video"]}
METRICS = {"planner_eval": "metrics/planner.json", "evaluate": "metrics/video.json", "spell": "metrics/spell.json",
           "report": "metrics/tables.md"}
PARAMS = {"train": ["model", "split"], "planner_train": ["split"], "planner_eval": ["split"],
          "evaluate": ["model", "split", "evaluate"], "spell": ["model", "split", "spell"]}


@pytest.fixture
def project(tmp_path, git, monkeypatch):
    """A DVC project of the pipeline's stage names, its workspace run on ecsm_copy, and a saved csm run."""
    stages = {}
    for name, deps in DEPS.items():
        stage = {"cmd": f"python stage.py {name}", "deps": ["stage.py", *deps]}
        if name in PARAMS:
            stage["params"] = PARAMS[name]
        stage["outs"] = OUTS.get(name, []) + ([{METRICS[name]: {"cache": False}}] if name in METRICS else [])
        stages[name] = stage
    (tmp_path / "dvc.yaml").write_text(yaml.safe_dump({"stages": stages}, sort_keys=False))
    (tmp_path / "stage.py").write_text(STAGE)
    (tmp_path / "judge_version.txt").write_text("v1")
    shutil.copyfile(REPO / "params.yaml", tmp_path / "params.yaml")
    (tmp_path / ".gitignore").write_text("/data/\n/models/\n/outputs/\n")
    monkeypatch.setenv("TRAINED_LOG", str(tmp_path.parent / f"{tmp_path.name}-trained.log"))
    monkeypatch.setenv("DVC_NO_ANALYTICS", "1")
    monkeypatch.chdir(tmp_path)
    dvc("init", "-q")
    dvc("remote", "add", "bundled", "remote")  # DVC writes it relative to .dvc/: ../remote
    (tmp_path / "remote").mkdir()
    (tmp_path / "remote" / ".keep").write_text("")

    set_params(tmp_path, model="csm")
    dvc("repro", "-q")  # what `seepp ablate` saves: the experiment's files at its commit
    for entry in RUN_FILES:
        if (tmp_path / entry).is_file():
            (tmp_path / "reports/runs/csm-random" / entry).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(tmp_path / entry, tmp_path / "reports/runs/csm-random" / entry)
    set_params(tmp_path, model="ecsm_copy")
    dvc("repro", "-q")
    git("add", "-A")
    git("commit", "-qm", "a workspace run and a saved one")
    return tmp_path


def dvc(*args):
    done = subprocess.run([sys.executable, "-m", "dvc", *args], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def set_params(root, **values):
    params = yaml.safe_load((root / "params.yaml").read_text())
    (root / "params.yaml").write_text(yaml.safe_dump({**params, **values}, sort_keys=False))


def read(root, path):
    return json.loads((root / "reports/runs/csm-random" / path).read_text())


def trained(root):
    return (root.parent / f"{root.name}-trained.log").read_text().splitlines()


def test_a_new_judge_reads_a_saved_run_from_its_bundled_models_and_nothing_retrains(project, git):
    lock_before = yaml.safe_load((project / "reports/runs/csm-random/dvc.lock").read_text())["stages"]
    params_before = (project / "reports/runs/csm-random/params.yaml").read_text()
    assert read(project, "metrics/video.json") == {"model": "csm", "split": "random", "video": "video of csm",
                                                    "judge": "judge v1"}
    done = bundle(project)  # the saved run's own models into remote/ beside the workspace's
    assert done["runs_without_models"] == []
    shutil.rmtree(project / ".dvc" / "cache")  # a clone that has only remote/: the csm model is nowhere else
    (project / "judge_version.txt").write_text("v2")  # a new judge
    dvc("repro", "-q", "judge")
    trainings = trained(project)

    origin = rejudge_run(project, "csm-random", lambda line: None)
    assert trained(project) == trainings  # nothing trained: not the planner, not the video model
    for path in ("metrics/video.json", "metrics/spell.json"):
        assert read(project, path) == {"model": "csm", "split": "random", "video": "video of csm", "judge": "judge v2"}
    assert read(project, "metrics/planner.json") == {"planner": "planner random"}  # its own stages' files kept
    lock = yaml.safe_load((project / "reports/runs/csm-random/dvc.lock").read_text())["stages"]
    here = yaml.safe_load((project / "dvc.lock").read_text())["stages"]
    for stage in ("planner_train", "planner_eval", "text_encoder", "train"):
        assert lock[stage] == lock_before[stage]  # what made its models, as it was
    assert lock["judge"] == here["judge"] != lock_before["judge"]
    judge_dep = next(dep for dep in lock["evaluate"]["deps"] if dep["path"] == "models/judge")
    assert judge_dep["md5"] == here["judge"]["outs"][0]["md5"]
    assert (project / "reports/runs/csm-random/params.yaml").read_text() == params_before  # nothing to change
    assert json.loads((project / "reports/runs/csm-random/metrics/headline.json").read_text())  # from the new numbers
    assert origin["rejudged"]["commit"] == git("rev-parse", "HEAD")
    assert not (project / "outputs" / "rejudge" / "csm-random").exists()


def test_a_clone_whose_judge_is_not_its_locks_is_refused_before_anything_runs(project):
    (project / "models" / "judge" / "w").write_text("a judge nobody locked")
    with pytest.raises(SeeppError, match=r"not what its dvc.lock says \(judge\)"):
        rejudge_run(project, "csm-random", lambda line: None)
    assert not (project / "outputs").exists()


def test_a_run_whose_models_are_kept_nowhere_is_refused_and_left_as_it_was(project):
    before = {p: p.read_bytes() for p in (project / "reports/runs").rglob("*") if p.is_file()}
    shutil.rmtree(project / ".dvc" / "cache")  # and nothing bundled
    with pytest.raises(SeeppError, match="models/planner, models/text_encoder, models/video is in neither the DVC cache"):
        rejudge_run(project, "csm-random", lambda line: None)
    assert {p: p.read_bytes() for p in (project / "reports/runs").rglob("*") if p.is_file()} == before


def test_the_report_after_an_ablation_is_its_dvc_stage_alone(project):
    """`seepp ablate` and `seepp rejudge` end with report_stage: dvc.lock records the report's run, and a
    stale stage upstream (here the judge, its version changed) is not re-run for it."""
    from seepp.experiments.ablation import report_stage

    (project / "metrics/tables.md").unlink()
    (project / "judge_version.txt").write_text("v2")
    before = yaml.safe_load((project / "dvc.lock").read_text())["stages"]
    report_stage(project, lambda line: None)
    assert (project / "metrics/tables.md").read_text() == "tables"
    assert (project / "models/judge/w").read_text() == "judge v1"
    after = yaml.safe_load((project / "dvc.lock").read_text())["stages"]
    assert after["judge"] == before["judge"] and "report" in after
    assert "judge" in dvc("status")  # still stale: only the report ran
