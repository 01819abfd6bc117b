"""Experiment tracking: MLflow with a sqlite store at the repository root.

Every stage logs through `tracked_run`, so all runs land in one `mlflow.db`, including runs of
queued DVC experiments, which execute in a temporary copy of the repo under .dvc/tmp/exps/ (the
URI is absolute and points back at the real root). Browse with `seepp ui`. A `dvc repro` or `dvc
exp run` groups its stages' runs under one parent run (`pipeline-<experiment>`), which carries the
whole params.yaml and, from the report stage, the headline metrics. Each run names the data it read
as MLflow datasets (the md5s of dvc.lock); each trained model is an MLflow Model registered under
`seepp-<name>`. A store moved with its `mlruns/` is re-homed first (seepp.core.mlflow_store).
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
from seepp.core.mlflow_store import rehome_store, stage_inputs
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


def open_store() -> None:
    """Before the store is opened: a store moved with its mlruns/ re-homed (seepp.core.mlflow_store)."""
    uri = tracking_uri()
    if uri.startswith("sqlite:///"):
        rehome_store(Path(uri[len("sqlite:///"):]), EXPERIMENT)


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
    from mlflow.entities import Param

    from seepp.core.options import read_params_file
    from seepp.core.paths import PARAMS_FILE

    own = {k: v for k, v in tags.items() if not k.startswith("mlflow.source.name")}
    run = client.create_run(experiment_id, run_name=f"pipeline-{experiment_name}",
                            tags={**own, "stage": "pipeline", "seepp.pipeline": key, "seepp.pid": str(pid)})
    whole = read_params_file(PARAMS_FILE) if PARAMS_FILE.is_file() else {}  # this workspace's: an experiment's own
    client.log_batch(run.info.run_id, params=[Param(k, str(v)[:500]) for k, v in flatten(whole).items()])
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


# Each trained model's registered name (`models:/seepp-ocr/latest`; a video model's adds its kind)
REGISTERED = {"planner": "seepp-planner", "ocr": "seepp-ocr", "judge": "seepp-judge",
              "text_encoder": "seepp-text-encoder", "video": "seepp-video"}
# The pyfunc models' seepp functions (seepp.core.mlflow_models): the one that loads a model folder, the one
# that runs it on predict's input. The planner is a transformers model (seepp.planner.train.log_mlflow_model).
PYFUNC_MODELS = {"ocr": ("seepp.ocr.model:OcrReader", "seepp.ocr.model:OcrReader.read"),
                 "judge": ("seepp.ocr.model:OcrReader", "seepp.ocr.model:OcrReader.read"),
                 "text_encoder": ("seepp.text.encoders:encoder_at", "seepp.text.encoders:TextEncoder.encode"),
                 "video": ("seepp.video.imagine:VideoPredictor", "seepp.video.imagine:imagine")}


class Run:
    """A thin handle on the active run: step metrics are buffered and sent in batches, since every sqlite
    write is a transaction, and kept as the run's curve (what the stage writes for `dvc plots`)."""

    def __init__(self, client, run_id: str, parent: str | None = None):
        self.client, self.run_id, self.parent = client, run_id, parent
        self._pending = []
        self._steps: dict[int, dict[str, float]] = {}

    def _metric(self, key: str, value: float, step: int):
        from mlflow.entities import Metric

        return Metric(key, float(value), int(time.time() * 1000), step)

    def log_step(self, step: int, **metrics: float):
        self._pending += [self._metric(k, v, step) for k, v in metrics.items()]
        self._steps.setdefault(int(step), {}).update({k: round(float(v), 6) for k, v in metrics.items()})
        if len(self._pending) >= 200:
            self.flush()

    def curve(self) -> list[dict]:
        """Every step logged, in order: {"step": s, metric: value, ...}, every row with every metric, None at
        the steps it was not logged at (a held-out loss: once an epoch), which plots leave out."""
        names = list(dict.fromkeys(name for values in self._steps.values() for name in values))
        return [{"step": step, **{name: values.get(name) for name in names}}
                for step, values in sorted(self._steps.items())]

    def log_metrics(self, metrics: dict, run_id: str | None = None):
        """Final numbers (nested dicts flattened to dotted keys; non-numbers skipped), to this run or `run_id`."""
        final = [self._metric(k, v, 0) for k, v in flatten(metrics).items()
                 if isinstance(v, (int, float)) and not isinstance(v, bool)]
        if run_id is None:
            self._pending += final
            self.flush()
        elif final:
            self.client.log_batch(run_id, metrics=final)

    def log_model(self, folder: Path, name: str, kind: str | None = None,
                  load_and_call: tuple[str, str] | None = None) -> str:
        """The trained model folder as an MLflow Model (seepp.core.mlflow_models, its functions
        PYFUNC_MODELS[name] unless given), registered as REGISTERED[name] (with `-kind`); -> its model URI."""
        import mlflow
        from importlib.metadata import version

        from seepp.core.mlflow_models import FolderModel

        # requirements given, so MLflow does not infer them by importing the model in a subprocess
        requirements = [f"{package}=={version(package)}" for package in ("torch", "numpy")]
        mlflow.set_tracking_uri(self.client.tracking_uri)
        with mlflow.start_run(run_id=self.run_id):  # our run, resumed in MLflow's fluent API; tracked_run ends it
            info = mlflow.pyfunc.log_model(name=name, python_model=FolderModel(*(load_and_call or PYFUNC_MODELS[name])),
                                           artifacts={"model": str(folder)}, pip_requirements=requirements,
                                           registered_model_name="-".join(filter(None, (REGISTERED[name], kind))))
        return info.model_uri

    def flush(self):
        if self._pending:
            self.client.log_batch(self.run_id, metrics=self._pending)
            self._pending = []


def _log_inputs(client, run_id: str, stage: str) -> None:
    """The data the DVC stage read, as MLflow datasets named by path, digested by dvc.lock's md5."""
    from mlflow.entities import Dataset, DatasetInput, InputTag

    inputs = [DatasetInput(Dataset(name=path, digest=md5[:36], source_type="local",
                                   source=(Path.cwd() / path).as_uri()), tags=[InputTag("mlflow.data.context", stage)])
              for path, md5 in stage_inputs(Path.cwd(), stage)]
    if inputs:
        client.log_inputs(run_id, datasets=inputs)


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
        open_store()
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
    handle = Run(client, run.info.run_id, parent)
    client.log_batch(run.info.run_id, params=[Param(k, str(v)[:500]) for k, v in flatten(params).items()])
    _log_inputs(client, run.info.run_id, stage)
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
