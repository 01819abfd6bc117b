"""The default run's models reach a fresh clone without training: `seepp pull` from the bundled remote
(remote/, in git), each file as dvc.lock names it; and the same models travel through a lab's own remote."""

import hashlib
import json
import os
import shutil
import subprocess
import sys

import pytest
import yaml

from seepp.experiments.bundle import REMOTE_DIR, model_stages
from tests.conftest import REPO

pytestmark = pytest.mark.slow  # a clone, DVC and a spelled word in pybullet


def run(args, cwd):
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=600,
                          env={**os.environ, "PYTHONPATH": str(cwd), "DVC_NO_ANALYTICS": "1"})


def model_files(root) -> dict[str, str]:
    """Every file under models/, by path: its md5 (DVC's hash)."""
    return {p.relative_to(root).as_posix(): hashlib.md5(p.read_bytes()).hexdigest()
            for p in sorted((root / "models").rglob("*")) if p.is_file()}


def locked_files(root) -> dict[str, str]:
    """What dvc.lock says models/ holds: each model folder's listing, read from the bundled remote."""
    lock = yaml.safe_load((root / "dvc.lock").read_text())["stages"]
    files = {}
    for stage in model_stages(root):
        for out in lock[stage]["outs"]:
            if out["path"].startswith("models/"):
                md5 = out["md5"]
                listing = json.loads((root / REMOTE_DIR / "files" / "md5" / md5[:2] / md5[2:]).read_text())
                files |= {f"{out['path']}/{entry['relpath']}": entry["md5"] for entry in listing}
    return files


@pytest.fixture(scope="module")
def clone(tmp_path_factory):
    """A fresh clone of the committed repository: no data, no models, no DVC cache, no MLflow store."""
    root = tmp_path_factory.mktemp("fresh") / "see-pp"
    subprocess.run(["git", "clone", "-q", str(REPO), str(root)], check=True, capture_output=True)
    assert not (root / "models").exists() and not (root / ".dvc" / "cache").exists()
    return root


def test_a_fresh_clone_pulls_the_default_models_as_dvc_lock_names_them_and_spells(clone):
    pulled = run([sys.executable, "-m", "seepp.cli", "pull"], clone)
    assert pulled.returncode == 0, pulled.stderr[-2000:]
    assert model_files(clone) == locked_files(clone) and len(model_files(clone)) >= 9
    assert "MLflow: the 12 runs that made them" in pulled.stdout  # every stage's but the params check's
    spelled = run([sys.executable, "-m", "seepp.cli", "spell", "Spell the word QUIZ", "--seed", "2", "--json"], clone)
    assert spelled.returncode == 0, spelled.stderr[-2000:]
    assert json.loads(spelled.stdout)["outcome"]["success"] is True


def test_the_models_travel_through_a_labs_own_remote(clone, tmp_path):
    """`dvc remote add` a shared folder, push the models there, and a clone without them pulls them back."""
    assert run([sys.executable, "-m", "seepp.cli", "pull"], clone).returncode == 0
    lab = tmp_path / "lab-remote"
    stages = model_stages(clone)
    for command in (["remote", "add", "lab", str(lab)], ["push", "--remote", "lab", *stages]):
        done = run([sys.executable, "-m", "dvc", *command], clone)
        assert done.returncode == 0, done.stderr[-2000:]
    before = model_files(clone)
    shutil.rmtree(clone / "models")
    shutil.rmtree(clone / ".dvc" / "cache")
    again = run([sys.executable, "-m", "dvc", "pull", "--remote", "lab", *stages], clone)
    assert again.returncode == 0, again.stderr[-2000:]
    assert model_files(clone) == before


def test_the_runs_that_made_the_models_travel_with_them_into_another_store(tiny_ocr, tmp_path, monkeypatch):
    """`seepp bundle`'s export of the workspace's latest finished run of each stage, imported by `seepp pull`
    into another clone's store: params, metric histories, datasets and status as they were, nested under the
    pull's run, the pulled OCR registered and reading as the OCR; a second import adds nothing."""
    import mlflow
    from mlflow.tracking import MlflowClient

    from seepp.core.tracking import EXPERIMENT, tracked_run
    from seepp.data.keyframes import frame_set
    from seepp.experiments.bundled_runs import RUNS_FILE, export_runs, import_runs

    made, fresh = tmp_path / "made", tmp_path / "fresh"
    for root in (made, fresh):
        (root / "models").mkdir(parents=True)
        shutil.copy(REPO / "dvc.yaml", root)
        shutil.copytree(tiny_ocr["dir"], root / "models" / "ocr")
    monkeypatch.setenv("SEEPP_MLFLOW_URI", f"sqlite:///{made / 'mlflow.db'}")
    for loss in (2.0, 1.0):  # an older run of the stage, then the one that wrote the model
        with tracked_run("ocr", {"ocr": {"epochs": int(loss)}}) as run:
            run.log_step(0, loss=loss)
            run.log_step(1, loss=loss / 2)
            run.log_metrics({"clean": {"letter": 90.0 + loss}})
    assert export_runs(made) == 1
    shutil.copytree(made / REMOTE_DIR, fresh / REMOTE_DIR)
    uri = f"sqlite:///{fresh / 'mlflow.db'}"
    monkeypatch.setenv("SEEPP_MLFLOW_URI", uri)
    assert import_runs(fresh) == 1 and import_runs(fresh) == 0
    client = MlflowClient(uri)
    runs = {r.data.tags["stage"]: r for r in client.search_runs([client.get_experiment_by_name(EXPERIMENT).experiment_id])}
    assert set(runs) == {"ocr", "pull"} and runs["ocr"].data.tags["mlflow.parentRunId"] == runs["pull"].info.run_id
    ocr = runs["ocr"]
    assert ocr.data.params == {"ocr.epochs": "1"} and ocr.data.metrics["clean.letter"] == 91.0
    assert [m.value for m in client.get_metric_history(ocr.info.run_id, "loss")] == [1.0, 0.5]
    assert ocr.info.status == "FINISHED" and (fresh / RUNS_FILE).is_file()
    mlflow.set_tracking_uri(uri)
    model = mlflow.pyfunc.load_model("models:/seepp-ocr/latest")
    images = frame_set(tiny_ocr["frames"], tiny_ocr["test"][:1], keyframes_only=True).images
    assert model.predict(images) == tiny_ocr["reader"].read(images)
    assert client.get_model_version("seepp-ocr", 1).run_id == ocr.info.run_id
