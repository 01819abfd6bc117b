"""The default run's trained models, bundled with the repository so a fresh clone uses them in minutes.

`remote/` is a DVC remote kept in git (`bundled` in .dvc/config, `verify = true`: DVC recomputes each
file's md5 as it pulls). It holds the outputs of the stages that write `models/` and nothing else: about
31 MB, so a clone grows by that once per retraining. No model hub or cloud bucket is reachable offline,
and a DVC remote keeps dvc.lock the one record of which bytes a run made. `seepp pull` fetches them;
`seepp bundle` writes the workspace's models there after a retraining (then commit `remote/`).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

from seepp.core.errors import SeeppError
from seepp.core.paths import JUDGE_DIR, OCR_DIR, RUNS_DIR
from seepp.experiments.deps import output_paths, pipeline_stages

REMOTE = "bundled"
REMOTE_DIR = Path("remote")
OBJECTS = Path("files/md5")  # a DVC 3 cache's layout, and its remote's
READERS = (OCR_DIR, JUDGE_DIR)  # the models that read a run; the others under models/ are the run's own


def model_stages(root: Path) -> list[str]:
    """The stages of dvc.yaml with an output under models/, in pipeline order."""
    return [name for name, stage in pipeline_stages(root).items()
            if any(out.startswith("models/") for out in output_paths(stage))]


def producing_stage(root: Path, path: Path) -> str | None:
    """The stage of dvc.yaml whose output `path` is (None: no stage writes it)."""
    return next((name for name, stage in pipeline_stages(root).items() if path.as_posix() in output_paths(stage)),
                None)


def run_models(lock_stages: dict) -> dict[str, str]:
    """dvc.lock's outputs under models/ (its `stages` mapping) that are a run's own, not a reader: path -> md5."""
    readers = {path.as_posix() for path in READERS}
    return {out["path"]: out["md5"] for stage in lock_stages.values() for out in stage.get("outs", [])
            if out["path"].startswith("models/") and out["path"] not in readers}


def object_path(store: Path, md5: str) -> Path:
    return store / OBJECTS / md5[:2] / md5[2:]


def object_names(store: Path, md5: str) -> set[str] | None:
    """The object names an output needs (a directory's listing and its files); None if `store` lacks any."""
    if not object_path(store, md5).is_file():
        return None
    names = {md5}
    if md5.endswith(".dir"):
        names |= {entry["md5"] for entry in json.loads(object_path(store, md5).read_text())}
    return names if all(object_path(store, name).is_file() for name in names) else None


def cache_dir(root: Path) -> Path:
    """The clone's DVC cache (`dvc cache dir`; .dvc/cache unless configured)."""
    shown = run_dvc(root, "cache", "dir")
    return Path(shown.stdout.strip()) if shown.returncode == 0 and shown.stdout.strip() else root / ".dvc" / "cache"


def keep_saved_runs(root: Path) -> tuple[set[str], list[str]]:
    """Copy each saved run's own models (reports/runs/*/dvc.lock) from the cache into remote/, where they are
    not there yet, so `seepp rejudge` re-reads the run later without retraining it; -> the object names
    kept, and the runs whose models are in neither (they need retraining to be re-read)."""
    cache, keep, without = cache_dir(root), set(), []
    for lock_file in sorted((root / RUNS_DIR).glob("*/dvc.lock")):
        stages = yaml.safe_load(lock_file.read_text())["stages"]
        for md5 in run_models(stages).values():
            names = object_names(root / REMOTE_DIR, md5) or object_names(cache, md5)
            if names is None:
                without.append(lock_file.parent.name)
                continue
            for name in names:
                if not object_path(root / REMOTE_DIR, name).is_file():
                    object_path(root / REMOTE_DIR, name).parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(object_path(cache, name), object_path(root / REMOTE_DIR, name))
            keep |= names
    return keep, sorted(set(without))


def run_dvc(root: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dvc", *args], cwd=root, capture_output=True, text=True)


def _failed(what: str, result: subprocess.CompletedProcess) -> SeeppError:
    said = [line for line in (result.stderr + result.stdout).splitlines() if line.strip()]
    return SeeppError(f"{what}: {said[-1] if said else f'dvc exited {result.returncode}'}")


def pull(root: Path) -> list[str]:
    """Fetch the bundled models into models/ (md5-checked by DVC); -> the stages whose outputs came."""
    stages = model_stages(root)
    result = run_dvc(root, "pull", "--remote", REMOTE, *stages)
    if result.returncode != 0:
        raise _failed(f"dvc pull --remote {REMOTE}", result)
    return stages


def _named_objects(root: Path, stages: list[str]) -> set[str]:
    """The remote's object names (md5, a directory's with .dir) that dvc.lock's outputs of `stages` need."""
    lock = yaml.safe_load((root / "dvc.lock").read_text())["stages"]
    return set().union(*(object_names(root / REMOTE_DIR, out["md5"]) or {out["md5"]} for stage in stages
                         for out in lock[stage].get("outs", []) if out["path"].startswith("models/")))


def bundle(root: Path) -> dict:
    """Push the workspace's models (those dvc.lock names) to remote/, and each saved run's own models (so it
    can be re-read without retraining), then drop every object there that none of them names; -> files
    kept and removed, and the saved runs whose models were nowhere."""
    stages = model_stages(root)
    result = run_dvc(root, "push", "--remote", REMOTE, *stages)
    if result.returncode != 0:
        raise _failed(f"dvc push --remote {REMOTE}", result)
    saved, without = keep_saved_runs(root)
    keep = _named_objects(root, stages) | saved
    removed = 0
    for path in sorted((root / REMOTE_DIR / OBJECTS).glob("*/*")):
        if path.parent.name + path.name not in keep:
            path.unlink()
            removed += 1
    return {"stages": stages, "objects": len(keep), "removed": removed, "runs_without_models": without}
