"""Re-read a saved run with this clone's readers, retraining nothing (issue 43, item 9).

A run `seepp ablate` saved under reports/runs/NAME keeps its dvc.lock, which names the bytes of its
own models (planner, text encoder, video model). When a reader changes (the judge, the OCR), every
run must be read again by it; retraining each to get its models back would cost the grid's hours
again. `seepp bundle` keeps those models in remote/ beside the default run's, and `rejudge` puts
them back in a scratch workspace (outputs/rejudge/NAME: this clone's code and readers, the run's
models and params) and runs the stages that read, `evaluate` and `spell`, alone there (`dvc repro
--single-item`), then saves the result as the run's: its own stages' entries in dvc.lock are the
ones that made its models, the reading stages' are this clone's.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

from seepp.core.errors import SeeppError
from seepp.core.files import write_json
from seepp.core.params import check_params
from seepp.core.paths import MANIFEST_DIR, PARAMS_FILE, RUNS_DIR
from seepp.core.tracking import tracking_uri
from seepp.experiments.ablation import ORIGIN, RUN_FILES
from seepp.experiments.bundle import READERS, REMOTE_DIR, cache_dir, object_names, object_path, run_dvc, run_models
from seepp.experiments.deps import output_paths, pipeline_stages
from seepp.experiments.workspaces import git_output, sync_workspace
from seepp.report.headline import HEADLINE_METRICS, write_headline

READING_STAGES = ("evaluate", "spell")  # the stages that read a run's models, run again here
# params.yaml sections the reading stages and the readers' stages use: this clone's, not the run's
READING_PARAMS = ("evaluate", "spell", "ocr", "judge", "sides")
SHARED_INPUTS = (MANIFEST_DIR, *READERS)  # this clone's, as its dvc.lock names them
SCRATCH = Path("outputs/rejudge")


def stores(root: Path) -> list[Path]:
    """Where a run's models may be: this clone's DVC cache, then the bundle (remote/)."""
    return [cache_dir(root), root / REMOTE_DIR]


def missing_models(where: list[Path], lock_stages: dict) -> list[str]:
    """The run's own models that none of the stores `where` holds whole."""
    return [path for path, md5 in run_models(lock_stages).items()
            if not any(object_names(s, md5) is not None for s in where)]


def place_output(stores: list[Path], md5: str, target: Path) -> None:
    """Write the output `md5` (a file or a .dir) at `target` from the first store holding all of it."""
    store = next(s for s in stores if object_names(s, md5) is not None)
    shutil.rmtree(target, ignore_errors=True)
    if not md5.endswith(".dir"):
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(object_path(store, md5), target)
        return
    for entry in json.loads(object_path(store, md5).read_text()):
        path = target / entry["relpath"]
        path.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(object_path(store, entry["md5"]), path)


def run_params(saved: dict, current: dict) -> dict:
    """The run's params with this clone's for what reads it (READING_PARAMS); checked as params.yaml is."""
    merged = {**saved, **{key: current[key] for key in READING_PARAMS if key in current}}
    try:
        check_params(json.loads(json.dumps(merged)))
    except SeeppError as refused:
        raise SeeppError(f"its params no longer load here ({refused}): retrain it (`seepp ablate`)") from None
    return merged


def reader_stages(root: Path) -> list[str]:
    """The stages that make the readers and the data they read (SHARED_INPUTS) and every stage upstream."""
    stages = pipeline_stages(root)
    makers = {path: name for name, stage in stages.items() for path in output_paths(stage)}
    wanted, todo = [], [makers[path.as_posix()] for path in SHARED_INPUTS]
    while todo:
        name = todo.pop()
        if name not in wanted:
            wanted.append(name)
            todo += [makers[dep] for dep in stages[name].get("deps", []) if dep in makers]
    return [name for name in stages if name in wanted]


def changed(status: dict) -> list[str]:
    """The stages `dvc status --json` says changed, an output only missing from the cache aside (the bytes are
    there as dvc.lock names them; a clone whose cache was pruned, or that pulled only some stages)."""
    def cache_only(entry) -> bool:
        return isinstance(entry, dict) and set(entry) == {"changed outs"} and \
            set(entry["changed outs"].values()) == {"not in cache"}

    return [stage for stage, entries in status.items() if not all(cache_only(entry) for entry in entries)]


def _own_stages(root: Path, name: str, saved_lock: dict, here_lock: dict, where: list[Path]) -> list[str]:
    """The stages that made the run's own models (kept as they were), once every refusal is passed."""
    readers = reader_stages(root)
    own = [stage for stage in pipeline_stages(root) if stage not in readers and stage not in (*READING_STAGES, "report")]
    absent = [stage for stage in own if stage not in saved_lock]
    if absent:
        raise SeeppError(f"{name} was saved before stage {absent[0]} existed: `seepp ablate` retrains it")
    if saved_lock.get("manifest", {}).get("outs") != here_lock["manifest"]["outs"]:
        raise SeeppError(f"{name} trained on other data than this clone's (data/manifests differ): "
                         f"`seepp ablate` retrains it")
    lost = missing_models(where, {stage: saved_lock[stage] for stage in own})
    if lost:
        raise SeeppError(f"{name}: its {', '.join(lost)} is in neither the DVC cache nor remote/: "
                         f"`seepp ablate` retrains it")
    makers = [stage for stage, entry in pipeline_stages(root).items()
              if set(output_paths(entry)) & {path.as_posix() for path in SHARED_INPUTS}]
    status = run_dvc(root, "status", "--json", *makers)  # and every stage upstream of them
    stale = ["dvc status failed"] if status.returncode else changed(json.loads(status.stdout or "{}"))
    if stale:
        raise SeeppError(f"this clone's data or readers are not what its dvc.lock says ({', '.join(stale)}): "
                         f"`seepp pull` brings the readers, `dvc repro judge ocr` the rest")
    return own


def _scratch(root: Path, saved: Path, params: dict, saved_lock: dict, own: list[str], where: list[Path]) -> Path:
    """A workspace of this clone's code, data and readers with the run's models, params, lock entries and files."""
    work = sync_workspace(root, root / SCRATCH / saved.name)
    for path in SHARED_INPUTS:  # the clone's data and readers, linked, not copied (DVC only reads them)
        shutil.rmtree(work / path, ignore_errors=True)
        shutil.copytree(root / path, work / path, copy_function=os.link)
    for path, md5 in run_models({stage: saved_lock[stage] for stage in own}).items():
        place_output(where, md5, work / path)
    saved_text = (saved / PARAMS_FILE).read_text()
    same = yaml.safe_load(saved_text) == params  # the run's own file, comments and all, where nothing changed
    (work / PARAMS_FILE).write_text(saved_text if same else yaml.safe_dump(params, sort_keys=False))
    here = yaml.safe_load((root / "dvc.lock").read_text())
    here["stages"] = {stage: saved_lock[stage] if stage in own else entry for stage, entry in here["stages"].items()}
    (work / "dvc.lock").write_text(yaml.safe_dump(here, sort_keys=False))
    for path in sorted((saved / "metrics").rglob("*")):  # what the run's own stages wrote comes along
        if path.is_file() and path.relative_to(saved) != HEADLINE_METRICS:  # written afresh from the new numbers
            (work / path.relative_to(saved)).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, work / path.relative_to(saved))
    return work


def _replace_saved(saved: Path, work: Path, origin: dict) -> None:
    """The scratch workspace's RUN_FILES become the saved run, the old one removed only once they are in place."""
    partial, old = (saved.with_name(saved.name + suffix) for suffix in (".partial", ".old"))
    shutil.rmtree(partial, ignore_errors=True)
    for entry in RUN_FILES:
        source = work / entry
        if source.is_dir():
            shutil.copytree(source, partial / entry)
        elif source.is_file():
            (partial / entry).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, partial / entry)
    write_headline(partial, HEADLINE_METRICS)
    write_json(partial / ORIGIN, origin)
    shutil.rmtree(old, ignore_errors=True)
    saved.replace(old)
    partial.replace(saved)
    shutil.rmtree(old)


def rejudge_run(root: Path, name: str, echo) -> dict:
    """Read the saved run NAME again with this clone's readers; -> its new origin record."""
    root = Path(root).resolve()
    saved = root / RUNS_DIR / name
    if not (saved / "dvc.lock").is_file():
        raise SeeppError(f"no saved run {name} (reports/runs/{name}/dvc.lock)")
    saved_lock = yaml.safe_load((saved / "dvc.lock").read_text())["stages"]
    where = stores(root)  # `dvc cache dir` asked once
    own = _own_stages(root, name, saved_lock, yaml.safe_load((root / "dvc.lock").read_text())["stages"], where)
    params = run_params(yaml.safe_load((saved / PARAMS_FILE).read_text()),
                        yaml.safe_load((root / PARAMS_FILE).read_text()))
    work = _scratch(root, saved, params, saved_lock, own, where)
    env = {**os.environ, "SEEPP_MLFLOW_URI": tracking_uri(),  # its MLflow runs land in this clone's store
           "PYTHONPATH": os.pathsep.join(filter(None, [str(work), os.environ.get("PYTHONPATH")]))}
    echo(f"{name}: dvc repro --single-item params {' '.join(READING_STAGES)} in {work}")
    if subprocess.call([sys.executable, "-m", "dvc", "repro", "--single-item", "params", *READING_STAGES],
                       cwd=work, env=env):
        raise SeeppError(f"{name}: the reading stages failed in {work} (kept there)")
    origin = json.loads((saved / ORIGIN).read_text()) if (saved / ORIGIN).is_file() else {}
    origin["rejudged"] = {"commit": git_output(root, "rev-parse", "HEAD"), "stages": list(READING_STAGES)}
    _replace_saved(saved, work, origin)
    shutil.rmtree(work)
    return origin
