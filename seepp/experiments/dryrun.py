"""What `dvc repro` (or `dvc exp run -S ...`) would run, and why, without running anything.

DVC's own dry runs fail here: `dvc repro --dry` stops at the first stage whose dependency an earlier
stage would write but has not (treeverse/dvc#9021: in a fresh clone, the render's data/params.checked),
and `dvc exp run --dry` runs in a temporary copy that lacks every uncached output, so it always stops
there. This reads what DVC reads instead: `dvc status` for the code, data and outputs, dvc.lock's
recorded params against the params the run would have, and dvc.yaml's graph for what follows.
"""

from __future__ import annotations

import json
import os
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from seepp.core.errors import SeeppError
from seepp.core.numbers import flatten
from seepp.core.paths import PARAMS_CHECKED
from seepp.experiments.deps import OUTPUT_KINDS, output_paths, pipeline_stages

UNCHANGING = {PARAMS_CHECKED.as_posix()}  # outputs whose bytes are the same after every run: nothing follows them


@dataclass
class StageRun:
    """A stage that would run, and why (its own changes first, then the stages it follows)."""
    name: str
    reasons: list[str] = field(default_factory=list)
    after: list[str] = field(default_factory=list)


def _few(names: list[str], most: int = 2) -> str:
    return ", ".join(names[:most]) + (f" and {len(names) - most} more" if len(names) > most else "")


def params_changed(recorded: dict, declared: list[str], params: dict) -> list[str]:
    """The dotted keys whose value the run would have differs from the one dvc.lock recorded (a declared
    section the lock never recorded differs too)."""
    keys = list(recorded) + [key for key in declared if key not in recorded]
    before, now = flatten({key: recorded.get(key) for key in keys}), flatten({key: params.get(key) for key in keys})
    return sorted(key for key in before.keys() | now.keys() if before.get(key) != now.get(key))


def _status_reasons(entries: list, produced: list[str]) -> list[str]:
    """dvc status's entries for one stage as reasons, but for params.yaml (params_changed reads it), outputs
    only missing from the cache (a repro does not re-run for those) and missing deps another stage writes
    (that stage comes first: "after" says so where it changes them)."""
    reasons = []
    for entry in entries:
        if isinstance(entry, str):  # "changed command", "always changed"
            reasons.append(entry.removeprefix("changed ") + " changed" if entry.startswith("changed ") else entry)
            continue
        for kind, states in entry.items():
            outputs = "outputs " if kind == "changed outs" else ""
            states = {path: state for path, state in states.items() if path != "params.yaml" and state != "not in cache"
                      and not (not outputs and state == "deleted" and any(_inside(path, out) for out in produced))}
            changed = sorted(path for path, state in states.items() if state != "deleted")
            missing = sorted(path for path, state in states.items() if state == "deleted")
            if changed:
                reasons.append(f"{outputs}{_few(changed)} changed")
            if missing:
                reasons.append(f"{outputs}{_few(missing)} missing" + (" (restored from DVC's cache if there)" if outputs else ""))
    return reasons


def dvc_status(root: Path) -> dict:
    done = subprocess.run(["dvc", "status", "--json"], cwd=root, capture_output=True, text=True,
                          env={**os.environ, "DVC_NO_ANALYTICS": "1"})
    if done.returncode:
        raise SeeppError(f"dvc status failed: {(done.stderr.strip().splitlines() or ['no message'])[-1]}")
    return json.loads(done.stdout or "{}")


def _inside(dep: str, path: str) -> bool:
    return dep == path or dep.startswith(path.rstrip("/") + "/")


def _writes(stage: dict) -> list[str]:
    return output_paths(stage, OUTPUT_KINDS)


def would_run(root: Path, params: dict, status: dict, targets: list[str] = ()) -> list[StageRun]:
    """The stages `dvc repro [targets]` would run with `params`, in pipeline order. A stage whose only change
    is missing outputs is restored from DVC's cache (or re-run to the same bytes), so no stage follows it."""
    stages = pipeline_stages(root)
    unknown = [name for name in targets if name not in stages]
    if unknown:
        raise SeeppError(f"no stage {_few(unknown)} in dvc.yaml (its stages: {', '.join(stages)})")
    lock = yaml.safe_load((root / "dvc.lock").read_text())["stages"] if (root / "dvc.lock").is_file() else {}
    deps = {name: [str(dep) for dep in stage.get("deps", [])] for name, stage in stages.items()}
    produced = [path for stage in stages.values() for path in _writes(stage)]
    runs, changing = [], {}  # changing: an output path -> the stage that writes it anew
    for name, stage in stages.items():
        run = StageRun(name, _status_reasons(status.get(name, []), produced))
        if name in lock:
            declared = [key for key in stage.get("params", []) if isinstance(key, str)]
            keys = params_changed(lock[name].get("params", {}).get("params.yaml", {}), declared, params)
            run.reasons[:0] = [f"params {_few(keys)}"] if keys else []
        else:
            run.reasons = ["never run"]
        run.after = sorted({writer for path, writer in changing.items() if any(_inside(dep, path) for dep in deps[name])})
        if run.reasons or run.after:
            runs.append(run)
            if run.after or any(not reason.startswith("outputs ") for reason in run.reasons):
                changing.update({path: name for path in _writes(stage) if path not in UNCHANGING})
    if targets:  # dvc repro TARGET runs the target and what it depends on
        needed = set(targets)
        for name in reversed(list(stages)):
            if name in needed:
                needed |= {other for other, stage in stages.items()
                           if any(_inside(dep, path) for path in _writes(stage) for dep in deps[name])}
        runs = [run for run in runs if run.name in needed]
    return runs
