"""Experiment tracking: MLflow with a sqlite store at the repository root.

Every training and evaluation stage logs through `tracked_run`, so all runs land in one
`mlflow.db`, including runs of queued DVC experiments, which execute in a temporary copy
of the repo under .dvc/tmp/exps/ (the URI is absolute and points back at the real root).
Browse with `mlflow ui --backend-store-uri sqlite:///mlflow.db --host 127.0.0.1`.
"""

from __future__ import annotations

import os
import subprocess
import time
from contextlib import contextmanager
from pathlib import Path

from seepp.core.numbers import flatten

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
os.environ.setdefault("DO_NOT_TRACK", "true")

EXPERIMENT = "seepp"
_QUEUED_WORKSPACE = f"{os.sep}.dvc{os.sep}tmp{os.sep}exps{os.sep}"


def repo_root(start: Path | None = None) -> Path:
    path = Path(start or Path.cwd()).resolve()
    text = str(path)
    if _QUEUED_WORKSPACE in text:
        return Path(text.split(_QUEUED_WORKSPACE)[0])
    return path


def tracking_uri() -> str:
    return os.environ.get("SEEPP_MLFLOW_URI") or f"sqlite:///{repo_root() / 'mlflow.db'}"


def _git_sha() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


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

    def flush(self):
        if self._pending:
            self.client.log_batch(self.run_id, metrics=self._pending)
            self._pending = []


@contextmanager
def tracked_run(stage: str, params: dict):
    """An MLflow run named after the stage, with its params, git sha and DVC experiment."""
    import mlflow
    from mlflow.entities import Param
    from mlflow.tracking import MlflowClient

    mlflow.set_tracking_uri(tracking_uri())
    client = MlflowClient()
    experiment = client.get_experiment_by_name(EXPERIMENT)
    experiment_id = experiment.experiment_id if experiment else client.create_experiment(EXPERIMENT)
    tags = {"stage": stage, "git_sha": _git_sha() or "unknown", "dvc_exp": os.environ.get("DVC_EXP_NAME", "workspace")}
    run = client.create_run(experiment_id, run_name=stage, tags=tags)
    handle = Run(client, run.info.run_id)
    client.log_batch(run.info.run_id, params=[Param(k, str(v)[:500]) for k, v in flatten(params).items()])
    status = "FAILED"
    try:
        yield handle
        status = "FINISHED"
    finally:
        handle.flush()
        client.set_terminated(run.info.run_id, status)
