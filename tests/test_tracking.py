"""MLflow tracking: what a run records, its name, and the runs that die or start together."""

import hashlib
import os
import shutil
import signal
import subprocess
import sys

from pathlib import Path

import pytest

from .conftest import REPO


def test_tracked_run_records_params_metrics_and_tags(tmp_path, monkeypatch):
    from mlflow.tracking import MlflowClient

    from seepp.core.tracking import EXPERIMENT, repo_root, tracked_run

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("SEEPP_MLFLOW_URI", uri)
    monkeypatch.setenv("DVC_EXP_NAME", "test-exp")
    with tracked_run("planner", {"planner": {"n_layer": 2}, "seed": 0}) as run:
        for step in range(3):
            run.log_step(step, loss=1.0 / (step + 1))
        run.log_metrics({"test_words": {"task_success": 99.5}})
        (tmp_path / "model").mkdir()
        (tmp_path / "model" / "weights.pt").write_bytes(b"w")
        uri_of_model = run.log_model(tmp_path / "model", "ocr", load_and_call=("pathlib:Path", "pathlib:Path.joinpath"))
    client = MlflowClient(uri)
    [found] = client.search_runs([client.get_experiment_by_name(EXPERIMENT).experiment_id])
    assert found.data.params["planner.n_layer"] == "2"
    assert found.data.tags["dvc_exp"] == "test-exp" and found.data.tags["stage"] == "planner"
    assert found.info.run_name == "planner-test-exp" and found.info.status == "FINISHED"
    assert found.data.tags["mlflow.source.git.commit"] == found.data.tags["git_sha"] != "unknown"
    assert found.data.tags["seepp.pid"] == str(os.getpid()) and found.data.tags["mlflow.user"]
    assert found.data.metrics["test_words.task_success"] == 99.5
    # an MLflow Model, registered: loading it runs the named loader on its copy of the folder
    import mlflow

    model = mlflow.pyfunc.load_model("models:/seepp-ocr/latest")
    assert Path(model.predict("weights.pt")).read_bytes() == b"w" and model.metadata.model_uuid in uri_of_model
    assert [v.version for v in client.search_model_versions("name = 'seepp-ocr'")] == [1]
    assert run.curve() == [{"step": 0, "loss": 1.0}, {"step": 1, "loss": 0.5}, {"step": 2, "loss": round(1 / 3, 6)}]
    assert found.info.artifact_uri.startswith((tmp_path / "mlruns").as_uri())  # beside the store, not the cwd
    assert (tmp_path / "mlruns").is_dir() and "mlflow.parentRunId" not in found.data.tags  # no dvc above pytest
    assert client.get_experiment_by_name(EXPERIMENT).tags["mlflow.experimentKind"] == "custom_model_development"
    assert [m.value for m in client.get_metric_history(found.info.run_id, "loss")] == [1.0, 0.5, 1 / 3]
    assert repo_root(REPO / ".dvc" / "tmp" / "exps" / "tmpab12" / "stages") == REPO


def test_run_names_say_stage_model_split_and_experiment():
    from seepp.core.tracking import run_name

    assert run_name("train", {"model": "ecsm_copy", "split": "unseen"}, "exp-1a2b") == "train-ecsm_copy-unseen-exp-1a2b"
    assert run_name("ocr", {"seed": 0}, "workspace") == "ocr-workspace"


def test_a_failing_stage_ends_its_run_failed(tmp_path, monkeypatch):
    from mlflow.tracking import MlflowClient

    from seepp.core.tracking import EXPERIMENT, tracked_run

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("SEEPP_MLFLOW_URI", uri)
    with pytest.raises(ValueError), tracked_run("ocr", {}):
        raise ValueError("a bug")
    client = MlflowClient(uri)
    [found] = client.search_runs([client.get_experiment_by_name(EXPERIMENT).experiment_id])
    assert found.info.status == "FAILED"


STAGE = """
import sys, time
from seepp.core.tracking import tracked_run
with tracked_run(sys.argv[1], {{"model": "csm"}}) as run:
    print(run.run_id, flush=True)
    time.sleep(float(sys.argv[2]))
"""


def _stage(uri: str, name: str, seconds: float) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", STAGE.format(), name, str(seconds)], stdout=subprocess.PIPE,
                            text=True, env={**os.environ, "SEEPP_MLFLOW_URI": uri}, cwd=REPO)


@pytest.mark.slow
def test_first_writers_of_a_new_store_all_succeed(tmp_path):
    """Four stages open a store that does not exist yet, at once: its schema is made once, under a lock."""
    from mlflow.tracking import MlflowClient

    from seepp.core.tracking import EXPERIMENT

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    stages = [_stage(uri, f"stage{i}", 0) for i in range(4)]
    assert [p.wait(timeout=120) for p in stages] == [0, 0, 0, 0]
    client = MlflowClient(uri)
    runs = client.search_runs([client.get_experiment_by_name(EXPERIMENT).experiment_id])
    assert sorted(r.info.run_name for r in runs) == [f"stage{i}-csm-workspace" for i in range(4)]
    assert {r.info.status for r in runs} == {"FINISHED"}


@pytest.mark.slow
def test_killed_and_terminated_stages_never_stay_running(tmp_path):
    """SIGTERM: the run ends FAILED at once. SIGKILL leaves no chance: the next stage's run finds it dead."""
    from mlflow.tracking import MlflowClient

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    client = MlflowClient(uri)
    ids = {}
    for name, sig in (("terminated", signal.SIGTERM), ("killed", signal.SIGKILL)):
        stage = _stage(uri, name, 600)
        ids[name] = stage.stdout.readline().strip()
        stage.send_signal(sig)
        stage.wait(timeout=60)
    assert client.get_run(ids["terminated"]).info.status == "FAILED"
    assert client.get_run(ids["killed"]).info.status == "RUNNING"  # nothing could run in a SIGKILLed process
    later = _stage(uri, "later", 0)
    assert later.wait(timeout=120) == 0
    assert client.get_run(ids["killed"]).info.status == "FAILED"
    assert client.get_run(ids["killed"]).data.tags["seepp.ended"] == "its process was found dead"


@pytest.mark.slow
def test_one_dvc_repro_nests_its_stages_under_one_parent_run(tmp_path):
    """A real `dvc repro` of two stages: both runs are children of one `pipeline-workspace` run;
    a second `dvc repro` makes a second parent."""
    from mlflow.tracking import MlflowClient

    from seepp.core.tracking import EXPERIMENT

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    repo = tmp_path / "repo"
    repo.mkdir()
    (repo / "stage.py").write_text("import sys\nfrom pathlib import Path\nfrom seepp.core.tracking import tracked_run\n"
                                   "with tracked_run(sys.argv[1], {}) as run:\n"
                                   "    Path('data', sys.argv[1]).write_text(sys.argv[1])\n"
                                   "    run.log_metrics({'headline': 1.5}, run_id=run.parent)\n")
    (repo / "params.yaml").write_text("seed: 3\nvideo:\n  epochs: 2\n")
    (repo / "data").mkdir()
    (repo / "dvc.yaml").write_text("stages:\n"
                                   "  first:\n    cmd: python stage.py first\n    outs: [data/first]\n"
                                   "  second:\n    cmd: python stage.py second\n    deps: [data/first]\n"
                                   "    outs: [data/second]\n")
    env = {**os.environ, "SEEPP_MLFLOW_URI": uri, "DVC_NO_ANALYTICS": "1"}
    env.pop("DVC_EXP_NAME", None)
    for command in (["git", "init", "-q"], ["dvc", "init", "-q"], ["dvc", "repro", "-q"], ["dvc", "repro", "-q", "-f"]):
        subprocess.run(command, cwd=repo, env=env, check=True, capture_output=True)
    client = MlflowClient(uri)
    runs = client.search_runs([client.get_experiment_by_name(EXPERIMENT).experiment_id])
    parents = {r.info.run_id: r for r in runs if r.data.tags["stage"] == "pipeline"}
    children = [r for r in runs if r.data.tags["stage"] != "pipeline"]
    assert len(parents) == 2 and len(children) == 4
    assert {r.info.run_name for r in parents.values()} == {"pipeline-workspace"}
    assert all(r.info.status == "FINISHED" for r in runs)
    by_parent = {}
    for child in children:
        by_parent.setdefault(child.data.tags["mlflow.parentRunId"], []).append(child.data.tags["stage"])
    assert set(by_parent) == set(parents) and all(sorted(v) == ["first", "second"] for v in by_parent.values())
    # the parent holds the whole params.yaml and what a stage logged to it; a stage names the data it read
    assert all(r.data.params == {"seed": "3", "video.epochs": "2"} and r.data.metrics == {"headline": 1.5}
               for r in parents.values())
    md5 = hashlib.md5(b"first").hexdigest()
    for child in children:
        names = [(d.dataset.name, d.dataset.digest, d.tags[0].value) for d in child.inputs.dataset_inputs]
        assert names == ([("data/first", md5, "second")] if child.data.tags["stage"] == "second" else [])


def test_a_finished_experiments_runs_get_its_own_commit(tmp_path, monkeypatch):
    from mlflow.tracking import MlflowClient

    from seepp.core.tracking import EXPERIMENT, tag_experiment_commit, tracked_run

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("SEEPP_MLFLOW_URI", uri)
    for name in ("exp-a", "exp-b"):
        monkeypatch.setenv("DVC_EXP_NAME", name)
        with tracked_run("train", {"model": "csm"}):
            pass
    assert tag_experiment_commit("exp-a", "a" * 40, "b" * 40) == 1
    client = MlflowClient(uri)
    runs = {r.data.tags["dvc_exp"]: r.data.tags for r in
            client.search_runs([client.get_experiment_by_name(EXPERIMENT).experiment_id])}
    assert runs["exp-a"]["mlflow.source.git.commit"] == "a" * 40 and runs["exp-a"]["seepp.baseline_commit"] == "b" * 40
    assert runs["exp-b"]["mlflow.source.git.commit"] == runs["exp-b"]["git_sha"]


def test_mlflow_server_auth_imports_so_seepp_ui_is_not_left_racing_on_it():
    """MLflow's server imports mlflow.server.auth on every GraphQL request until it succeeds; while one is half
    done its assistant endpoints answer 500 (CI saw it). With Flask-WTF installed the import holds, and auth stays
    off: the UI serves without credentials."""
    import mlflow.server.auth as auth

    assert not auth.is_auth_enabled()


@pytest.mark.slow
def test_seepp_ui_serves_mlflow_and_its_address_opens_on_the_runs_in_chromium(tmp_path):
    """`seepp ui` on a store holding two stages' runs: Chromium, with nothing in its storage (a first visit),
    opens the printed address on the list of those runs, not on GenAI's overview, and the server answers no
    request with an error of its own (5xx)."""
    import socket
    import threading
    import urllib.request

    from playwright.sync_api import sync_playwright

    env = {**os.environ, "SEEPP_MLFLOW_URI": f"sqlite:///{tmp_path / 'mlflow.db'}", "DVC_EXP_NAME": "ui-check"}
    script = ("from seepp.core.tracking import tracked_run\n"
              "for stage in ('planner', 'train'):\n"
              "    with tracked_run(stage, {'seed': 0, 'model': 'ecsm_copy', 'split': 'random'}) as run:\n"
              "        run.log_step(0, loss=0.5)\n")
    subprocess.run([sys.executable, "-c", script], env=env, check=True, capture_output=True, timeout=120)
    with socket.socket() as free:
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    server = subprocess.Popen([sys.executable, "-m", "seepp.cli", "ui", "--port", str(port)], env=env, cwd=tmp_path,
                              stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        lines = iter(server.stderr.readline, "")  # MLflow's own log lines come first
        address = next(line for line in lines if line.startswith("runs: ")).strip().removeprefix("runs: ")
        threading.Thread(target=lambda: [None for _ in lines], daemon=True).start()  # a full pipe would stall it
        assert address.startswith(f"http://127.0.0.1:{port}/#/experiments/") and address.endswith("/runs")
        urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=10)  # the address comes once it answers
        failed = []
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path="/usr/bin/chromium", args=["--no-sandbox"])
            page = browser.new_page()
            page.on("response", lambda response: failed.append(response.url) if response.status >= 500 else None)
            page.goto(address)
            page.wait_for_selector("text=train-ecsm_copy-random-ui-check", timeout=60_000)
            text = page.inner_text("body")
            browser.close()
        assert "planner-ecsm_copy-random-ui-check" in text and "Send your first trace" not in text
        assert not failed, failed
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=30)


def test_a_store_copied_with_its_artifacts_reads_and_writes_its_own(tmp_path, monkeypatch):
    """MLflow stores artifact locations absolute: a clone's mlflow.db and mlruns/ copied elsewhere, the
    original gone, still load their models, and a new run writes beside the copy."""
    import mlflow
    from mlflow.tracking import MlflowClient

    from seepp.core.tracking import EXPERIMENT, open_store, tracked_run

    first, copy = tmp_path / "first", tmp_path / "copy"
    (first / "model").mkdir(parents=True)
    (first / "model" / "weights.pt").write_bytes(b"w")
    monkeypatch.setenv("SEEPP_MLFLOW_URI", f"sqlite:///{first / 'mlflow.db'}")
    with tracked_run("judge", {}) as run:
        run.log_model(first / "model", "judge", load_and_call=("pathlib:Path", "pathlib:Path.joinpath"))
    shutil.copytree(first, copy)
    shutil.rmtree(first)
    uri = f"sqlite:///{copy / 'mlflow.db'}"
    monkeypatch.setenv("SEEPP_MLFLOW_URI", uri)
    open_store()
    mlflow.set_tracking_uri(uri)
    model = mlflow.pyfunc.load_model("models:/seepp-judge/1")
    assert Path(model.predict("weights.pt")).read_bytes() == b"w"
    with tracked_run("judge", {}) as again:
        pass
    client = MlflowClient(uri)
    assert client.get_run(again.run_id).info.artifact_uri.startswith((copy / "mlruns").as_uri())
    assert client.get_experiment_by_name(EXPERIMENT).artifact_location == (copy / "mlruns").as_uri()
    assert not first.exists()


def test_a_curve_has_every_metric_in_every_row(tmp_path, monkeypatch):
    from seepp.core.tracking import tracked_run

    monkeypatch.setenv("SEEPP_MLFLOW_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    with tracked_run("planner_train", {}) as run:
        run.log_step(1, loss=2.0)
        run.log_step(2, loss=1.0)
        run.log_step(2, held_out_loss=1.25)
    assert run.curve() == [{"step": 1, "loss": 2.0, "held_out_loss": None},
                           {"step": 2, "loss": 1.0, "held_out_loss": 1.25}]


@pytest.mark.slow
def test_the_ocr_as_an_mlflow_model_reads_as_the_ocr(tiny_ocr, tmp_path, monkeypatch):
    """The trained OCR logged by its stage's call, loaded back by its registered name, reads a rendered
    test keyframe as OcrReader does."""
    import mlflow

    from seepp.core.tracking import tracked_run
    from seepp.data.keyframes import frame_set

    monkeypatch.setenv("SEEPP_MLFLOW_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    with tracked_run("ocr", {}) as run:
        run.log_model(tiny_ocr["dir"], "ocr")  # as the ocr stage logs it
    images = frame_set(tiny_ocr["frames"], tiny_ocr["test"][:2], keyframes_only=True).images
    model = mlflow.pyfunc.load_model("models:/seepp-ocr/latest")
    assert model.predict(images) == tiny_ocr["reader"].read(images)
