"""The default run's trained models, bundled with the repository so a fresh clone uses them in minutes.

`remote/` is a DVC remote kept in git (`bundled` in .dvc/config, `verify = true`: DVC recomputes each
file's md5 as it pulls). It holds the outputs of the stages that write `models/` and nothing else: about
31 MB, so a clone grows by that once per retraining. No model hub or cloud bucket is reachable offline,
and a DVC remote keeps dvc.lock the one record of which bytes a run made. `seepp pull` fetches them;
`seepp bundle` writes the workspace's models there after a retraining (then commit `remote/`).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import yaml

from seepp.core.errors import SeeppError
from seepp.experiments.deps import output_paths, pipeline_stages

REMOTE = "bundled"
REMOTE_DIR = Path("remote")


def model_stages(root: Path) -> list[str]:
    """The stages of dvc.yaml with an output under models/, in pipeline order."""
    return [name for name, stage in pipeline_stages(root).items()
            if any(out.startswith("models/") for out in output_paths(stage))]


def producing_stage(root: Path, path: Path) -> str | None:
    """The stage of dvc.yaml whose output `path` is (None: no stage writes it)."""
    return next((name for name, stage in pipeline_stages(root).items() if path.as_posix() in output_paths(stage)),
                None)


def _dvc(root: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dvc", *args], cwd=root, capture_output=True, text=True)


def _failed(what: str, result: subprocess.CompletedProcess) -> SeeppError:
    said = [line for line in (result.stderr + result.stdout).splitlines() if line.strip()]
    return SeeppError(f"{what}: {said[-1] if said else f'dvc exited {result.returncode}'}")


def pull(root: Path) -> list[str]:
    """Fetch the bundled models into models/ (md5-checked by DVC); -> the stages whose outputs came."""
    stages = model_stages(root)
    result = _dvc(root, "pull", "--remote", REMOTE, *stages)
    if result.returncode != 0:
        raise _failed(f"dvc pull --remote {REMOTE}", result)
    return stages


def _named_objects(root: Path, stages: list[str]) -> set[str]:
    """The remote's object names (md5, a directory's with .dir) that dvc.lock's outputs of `stages` need."""
    import json

    lock = yaml.safe_load((root / "dvc.lock").read_text())["stages"]
    names = set()
    for stage in stages:
        for out in lock[stage].get("outs", []):
            if not out["path"].startswith("models/"):
                continue
            names.add(out["md5"])
            if out["md5"].endswith(".dir"):
                listing = root / REMOTE_DIR / "files" / "md5" / out["md5"][:2] / out["md5"][2:]
                names |= {entry["md5"] for entry in json.loads(listing.read_text())}
    return names


def bundle(root: Path) -> dict:
    """Push the workspace's models (those dvc.lock names) to remote/, then drop every object there that
    dvc.lock no longer names, so the bundle holds one run's models; -> files kept and removed."""
    stages = model_stages(root)
    result = _dvc(root, "push", "--remote", REMOTE, *stages)
    if result.returncode != 0:
        raise _failed(f"dvc push --remote {REMOTE}", result)
    keep = _named_objects(root, stages)
    removed = 0
    for path in sorted((root / REMOTE_DIR / "files" / "md5").glob("*/*")):
        if path.parent.name + path.name not in keep:
            path.unlink()
            removed += 1
    return {"stages": stages, "objects": len(keep), "removed": removed}
