"""Experiment tracking: MLflow with a sqlite store at the repository root.

Every training and evaluation stage logs through `tracked_run`, so all runs land in one
`mlflow.db`, including runs of queued DVC experiments, which execute in a temporary copy
of the repo under .dvc/tmp/exps/ (the URI is absolute and points back at the real root).
Browse with `mlflow ui --backend-store-uri sqlite:///mlflow.db --host 127.0.0.1`. A `dvc repro`
or `dvc exp run` groups its stages' runs under one parent run (`pipeline-<experiment>`).
"""

from __future__ import annotations

import getpass
import os
import socket
import subprocess
import time
from contextlib import contextmanager, nullcontext
from pathlib import Path

from seepp.core.errors import sigterm_raises_exit
from seepp.core.files import file_lock
from seepp.core.numbers import flatten

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
os.environ.setdefault("DO_NOT_TRACK", "true")

EXPERIMENT = "seepp"
KIND_TAG, KIND = "mlflow.experimentKind", "custom_model_development"  # the UI opens it on its runs, not GenAI's traces
_QUEUED_WORKSPACE = f"{os.sep}.dvc{os.sep}tmp{os.sep}exps{os.sep}"


def repo_root(start: Path | None = None) -> Path:
    path = Path(start or Path.cwd()).resolve()
    text = str(path)
    if _QUEUED_WORKSPACE in text:
        return Path(text.split(_QUEUED_WORKSPACE)[0])
    return path


def tracking_uri() -> str:
    return os.environ.get("SEEPP_MLFLOW_URI") or f"sqlite:///{repo_root() / 'mlflow.db'}"


def _artifact_location() -> str | None:
    """Artifacts beside a sqlite store (`mlruns/` next to `mlflow.db`), wherever the stage runs from.
    MLflow resolves a relative location against the working folder and stores it absolute
    (mlflow#7670), so the location is absolute either way; None: the store's own default."""
    uri = tracking_uri()
    return (Path(uri[len("sqlite:///"):]).parent / "mlruns").as_uri() if uri.startswith("sqlite:///") else None


def _store_lock() -> Path | None:
    """The lock file beside a sqlite store: its schema is created (migrated) by the first client
    that opens it, and two first clients at once leave it half-made."""
    uri = tracking_uri()
    return Path(uri[len("sqlite:///"):] + ".lock") if uri.startswith("sqlite:///") else None


def _git(*args: str) -> str | None:
    try:
        return subprocess.run(["git", *args], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def _end_dead_runs(client, experiment_id: str) -> None:
    """Runs this machine started that are still RUNNING though their process is gone (SIGKILL,
    a power cut): marked FAILED, so the run list never shows a dead stage as running."""
    host = socket.gethostname()
    for run in client.search_runs([experiment_id], "attributes.status = 'RUNNING'", max_results=1000):
        tags = run.data.tags
        if tags.get("seepp.host") == host and tags.get("seepp.pid", "").isdigit() and not _alive(int(tags["seepp.pid"])):
            client.set_tag(run.info.run_id, "seepp.ended", "its process was found dead")
            client.set_terminated(run.info.run_id, "FAILED")


def _dvc_ancestor() -> tuple[int, str] | None:
    """(pid, start time) of the nearest ancestor process running `dvc` (Linux's /proc), else None."""
    pid = os.getppid()
    while pid > 1:
        try:
            command = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            return None
        if any(Path(part.decode(errors="replace")).name == "dvc" for part in command[:3]):  # dvc, python -m dvc
            return pid, stat.rsplit(")", 1)[1].split()[19]  # field 22: start time, so a reused pid differs
        pid = int(stat.rsplit(")", 1)[1].split()[1])
    return None


def pipeline_key() -> tuple[str, int] | None:
    """What groups this stage's run with its pipeline's other stages, and the pid that runs them:
    the `dvc repro` or `dvc exp run` process above this one and the experiment's name (a queue's
    worker runs several). None for a stage run on its own."""
    found = _dvc_ancestor()
    if found is None:
        return None
    pid, started = found
    return f"{socket.gethostname()}:{pid}:{started}:{os.environ.get('DVC_EXP_NAME', 'workspace')}", pid


def _parent_run(client, experiment_id: str, experiment_name: str, tags: dict) -> str | None:
    """The run that nests this pipeline run's stages, found by its key or created."""
    key = pipeline_key()
    if key is None:
        return None
    key, pid = key
    found = client.search_runs([experiment_id], f"tags.`seepp.pipeline` = '{key}'", max_results=1)
    if found:
        client.update_run(found[0].info.run_id, status="RUNNING")
        return found[0].info.run_id
    own = {k: v for k, v in tags.items() if not k.startswith("mlflow.source.name")}
    run = client.create_run(experiment_id, run_name=f"pipeline-{experiment_name}",
                            tags={**own, "stage": "pipeline", "seepp.pipeline": key, "seepp.pid": str(pid)})
    return run.info.run_id


def tag_experiment_commit(experiment_name: str, commit: str, baseline: str | None) -> int:
    """Give the runs of a finished DVC experiment its own commit as their source commit (while it
    ran, only its baseline existed); -> how many runs were tagged."""
    from mlflow.tracking import MlflowClient

    lock = _store_lock()
    with file_lock(lock) if lock else nullcontext():
        client = MlflowClient(tracking_uri())
        experiment = client.get_experiment_by_name(EXPERIMENT)
    if experiment is None:
        return 0
    runs = client.search_runs([experiment.experiment_id], f"tags.dvc_exp = '{experiment_name}'", max_results=1000)
    for run in runs:
        client.set_tag(run.info.run_id, "mlflow.source.git.commit", commit)
        if baseline:
            client.set_tag(run.info.run_id, "seepp.baseline_commit", baseline)
    return len(runs)


def run_name(stage: str, params: dict, experiment: str) -> str:
    """stage-model-split-experiment, from what the stage logs (`train-ecsm_copy-random-workspace`)."""
    return "-".join(str(part) for part in (stage, params.get("model"), params.get("split"), experiment) if part)


class Run:
    """A thin handle on the active run: step metrics are buffered and sent in batches,
    since every sqlite write is a transaction."""

    def __init__(self, client, run_id: str):
        self.client, self.run_id = client, run_id
        self._pending = []

    def _metric(self, key: str, value: float, step: int):
        from mlflow.entities import Metric

        return Metric(key, float(value), int(time.time() * 1000), step)

    def log_step(self, step: int, **metrics: float):
        self._pending += [self._metric(k, v, step) for k, v in metrics.items()]
        if len(self._pending) >= 200:
            self.flush()

    def log_metrics(self, metrics: dict):
        """Final numbers (nested dicts flattened to dotted keys; non-numbers skipped)."""
        self._pending += [self._metric(k, v, 0) for k, v in flatten(metrics).items()
                          if isinstance(v, (int, float)) and not isinstance(v, bool)]
        self.flush()

    def log_model(self, folder: Path):
        """The trained model's files, as the run's `model` artifacts (what the stage wrote to its out)."""
        self.client.log_artifacts(self.run_id, str(folder), "model")

    def flush(self):
        if self._pending:
            self.client.log_batch(self.run_id, metrics=self._pending)
            self._pending = []


@contextmanager
def tracked_run(stage: str, params: dict):
    """An MLflow run named stage-model-split-experiment, with its params, MLflow's source tags, and
    this process's host and pid; ended FAILED if the stage raises, is interrupted or is terminated."""
    import mlflow
    from mlflow.entities import Param
    from mlflow.tracking import MlflowClient

    mlflow.set_tracking_uri(tracking_uri())
    experiment_name = os.environ.get("DVC_EXP_NAME", "workspace")
    commit = _git("rev-parse", "HEAD")
    tags = {"stage": stage, "dvc_exp": experiment_name, "git_sha": commit or "unknown",
            "mlflow.source.name": f"stages/{stage}.py", "mlflow.source.type": "LOCAL",
            "mlflow.user": getpass.getuser(), "seepp.host": socket.gethostname(), "seepp.pid": str(os.getpid())}
    if commit:
        tags["mlflow.source.git.commit"] = commit
        tags["seepp.git_dirty"] = str(bool(_git("status", "--porcelain", "--untracked-files=no")))
    lock = _store_lock()
    with file_lock(lock) if lock else nullcontext():
        client = MlflowClient()
        experiment = client.get_experiment_by_name(EXPERIMENT)
        experiment_id = experiment.experiment_id if experiment else client.create_experiment(
            EXPERIMENT, artifact_location=_artifact_location())
        if not experiment or experiment.tags.get(KIND_TAG) != KIND:
            client.set_experiment_tag(experiment_id, KIND_TAG, KIND)
        _end_dead_runs(client, experiment_id)
        parent = _parent_run(client, experiment_id, experiment_name, tags)
        if parent is not None:
            tags["mlflow.parentRunId"] = parent
        run = client.create_run(experiment_id, run_name=run_name(stage, params, experiment_name), tags=tags)
    handle = Run(client, run.info.run_id)
    client.log_batch(run.info.run_id, params=[Param(k, str(v)[:500]) for k, v in flatten(params).items()])
    status = "FAILED"
    try:
        with sigterm_raises_exit():  # SIGTERM: the run ends FAILED
            yield handle
        status = "FINISHED"
    finally:
        handle.flush()
        client.set_terminated(run.info.run_id, status)
        if parent is not None:  # finished as of its last stage; the next one sets it running again
            client.set_terminated(parent, status)
