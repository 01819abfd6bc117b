"""The MLflow runs that made the bundled models travel with them.

`seepp bundle` writes remote/runs.json.gz: for each stage of dvc.yaml, the latest finished run of the
workspace (the run that wrote what dvc.lock records: its params, every metric with its history, its tags
and the datasets it read; no artifacts, as the models are the bundle's DVC objects). `seepp pull` puts them
into this clone's store, nested under the pull's own run, and registers each pulled model under its name
(seepp.core.tracking.REGISTERED), linked to the imported run that trained it. A bundle already imported
is not imported twice.
"""

from __future__ import annotations

import gzip
import hashlib
import json
from pathlib import Path

from seepp.core.paths import JUDGE_DIR, OCR_DIR, PLANNER_DIR, TEXT_ENCODER_DIR, VIDEO_DIR
from seepp.experiments.bundle import REMOTE_DIR
from seepp.experiments.deps import pipeline_stages

RUNS_FILE = REMOTE_DIR / "runs.json.gz"
# the stages whose run logged a model, the model's name and folder
MODEL_OF_STAGE = {"planner_train": ("planner", PLANNER_DIR), "ocr": ("ocr", OCR_DIR), "judge": ("judge", JUDGE_DIR),
                  "text_encoder": ("text_encoder", TEXT_ENCODER_DIR), "train": ("video", VIDEO_DIR)}
_LEFT_OUT_TAGS = ("mlflow.parentRunId", "mlflow.log-model.history", "seepp.pid", "seepp.pipeline")


def _client():
    from mlflow.tracking import MlflowClient

    from seepp.core.tracking import open_store, tracking_uri

    open_store()
    return MlflowClient(tracking_uri())


def _record(client, run) -> dict:
    metrics = {key: [[m.step, m.value, m.timestamp] for m in client.get_metric_history(run.info.run_id, key)]
               for key in sorted(run.data.metrics)}
    return {"run_id": run.info.run_id, "name": run.info.run_name, "status": run.info.status,
            "start_time": run.info.start_time, "end_time": run.info.end_time, "params": dict(sorted(run.data.params.items())),
            "tags": {k: v for k, v in sorted(run.data.tags.items()) if k not in _LEFT_OUT_TAGS},
            "metrics": metrics,
            "datasets": [{"name": d.dataset.name, "digest": d.dataset.digest, "source_type": d.dataset.source_type,
                          "source": d.dataset.source, "context": next((t.value for t in d.tags), "")}
                         for d in run.inputs.dataset_inputs]}


def export_runs(root: Path) -> int:
    """remote/runs.json.gz from the workspace store; -> how many runs it holds (0: no store, nothing written)."""
    from seepp.core.tracking import EXPERIMENT

    client = _client()
    experiment = client.get_experiment_by_name(EXPERIMENT)
    if experiment is None:
        return 0
    records = []
    for stage in pipeline_stages(root):
        found = client.search_runs([experiment.experiment_id], f"tags.stage = '{stage}' and tags.dvc_exp = 'workspace' "
                                   "and attributes.status = 'FINISHED'", order_by=["attributes.start_time DESC"],
                                   max_results=1)
        records += [_record(client, run) for run in found]
    text = json.dumps({"runs": records}, sort_keys=True).encode()
    (root / RUNS_FILE).parent.mkdir(parents=True, exist_ok=True)
    with open(root / RUNS_FILE, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0) as packed:
        packed.write(text)  # mtime 0: the same runs, the same bytes
    return len(records)


def _recreate(client, experiment_id: str, record: dict, parent: str, bundle: str) -> str:
    from mlflow.entities import Dataset, DatasetInput, InputTag, Metric, Param

    tags = {**record["tags"], "mlflow.parentRunId": parent, "seepp.bundle": bundle,
            "seepp.imported_from": record["run_id"]}
    run = client.create_run(experiment_id, start_time=record["start_time"], tags=tags, run_name=record["name"])
    run_id = run.info.run_id
    client.log_batch(run_id, params=[Param(k, v) for k, v in record["params"].items()])
    points = [Metric(key, value, timestamp, step) for key, history in record["metrics"].items()
              for step, value, timestamp in history]
    for start in range(0, len(points), 1000):  # MLflow takes at most 1000 metrics a batch
        client.log_batch(run_id, metrics=points[start:start + 1000])
    if record["datasets"]:
        client.log_inputs(run_id, datasets=[DatasetInput(Dataset(d["name"], d["digest"], d["source_type"], d["source"]),
                                                         tags=[InputTag("mlflow.data.context", d["context"])])
                                            for d in record["datasets"]])
    return run_id


def import_runs(root: Path) -> int:
    """remote/runs.json.gz into this clone's store, the pulled models registered; -> how many runs came in
    (0: no bundle of runs, or this one was imported already)."""
    from seepp.core.tracking import EXPERIMENT, Run, tracked_run
    from seepp.planner.train import log_mlflow_model

    path = Path(root) / RUNS_FILE
    if not path.is_file():
        return 0
    packed = path.read_bytes()
    bundle = hashlib.sha256(packed).hexdigest()[:16]
    client = _client()
    experiment = client.get_experiment_by_name(EXPERIMENT)
    # imported already: a pull of this bundle that finished (one stopped half-way is imported again)
    done = f"tags.`seepp.bundle` = '{bundle}' and tags.stage = 'pull' and attributes.status = 'FINISHED'"
    if experiment and client.search_runs([experiment.experiment_id], done, max_results=1):
        return 0
    records = json.loads(gzip.decompress(packed))["runs"]
    with tracked_run("pull", {"bundle": bundle}) as pulling:
        client.set_tag(pulling.run_id, "seepp.bundle", bundle)
        experiment_id = client.get_run(pulling.run_id).info.experiment_id
        for record in records:
            run_id = _recreate(client, experiment_id, record, pulling.run_id, bundle)
            if record["tags"].get("stage") in MODEL_OF_STAGE:
                name, folder = MODEL_OF_STAGE[record["tags"]["stage"]]
                imported = Run(client, run_id)
                if name == "planner":
                    log_mlflow_model(imported, Path(root) / folder)
                else:
                    imported.log_model(Path(root) / folder, name, kind=record["params"].get("model"))
            client.set_terminated(run_id, record["status"], end_time=record["end_time"])
    return len(records)
