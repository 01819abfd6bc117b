"""CI's gate: the pipeline's metrics against a committed baseline, and the key metrics' floors.

`.ci/baseline.json` holds every number of the metric files `dvc.yaml` declares, from a real
run of the ci profile (`seepp check --update` writes it, with the commit it ran at), so
`seepp check` after `seepp repro --profile ci` prints what moved, like `dvc metrics diff`
(which compares git revisions: the committed metrics are the default profile's, not ci's).
`.ci/floors.yaml` names the key metrics and their floors, for the run just made (`ci`) and
for the committed default-profile results (`committed`, read from HEAD); one below its
floor fails the check.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import yaml

from seepp.core.errors import SeeppError
from seepp.core.numbers import flatten

BASELINE = Path(".ci/baseline.json")
FLOORS = Path(".ci/floors.yaml")


def metric_files(root: Path) -> list[str]:
    """The metric files dvc.yaml's stages declare, in stage order."""
    stages = yaml.safe_load((root / "dvc.yaml").read_text())["stages"]
    return [next(iter(entry)) if isinstance(entry, dict) else entry
            for stage in stages.values() for entry in stage.get("metrics", [])]


def numbers(tree) -> dict[str, float]:
    """Every number in a JSON tree, by its dotted path (list items by index)."""
    return {name: value for name, value in flatten(tree, into_lists=True).items()
            if isinstance(value, int | float) and not isinstance(value, bool)}


def read_metrics(root: Path, revision: str | None = None) -> dict[str, dict[str, float]]:
    """file -> dotted key -> number, from the working tree or (revision) from git."""
    metrics = {}
    for name in metric_files(root):
        if revision is None:
            text = (root / name).read_text() if (root / name).is_file() else None
        else:
            shown = subprocess.run(["git", "show", f"{revision}:{name}"], cwd=root, capture_output=True, text=True)
            text = shown.stdout if shown.returncode == 0 else None
        if text is not None:
            metrics[name] = numbers(json.loads(text))
    return metrics


def diff(old: dict[str, dict[str, float]], new: dict[str, dict[str, float]]) -> list[dict]:
    """The metrics that moved (or appeared, or went): file, key, old, new, change."""
    rows = []
    for name in sorted(set(old) | set(new)):
        before, after = old.get(name, {}), new.get(name, {})
        for key in sorted(set(before) | set(after)):
            a, b = before.get(key), after.get(key)
            if a != b:
                change = round(b - a, 6) if a is not None and b is not None else None
                rows.append({"file": name, "key": key, "old": a, "new": b, "change": change})
    return rows


def broken_floors(floors: dict[str, dict[str, float]], metrics: dict[str, dict[str, float]], where: str) -> list[str]:
    """One line per key metric below its floor, or missing."""
    broken = []
    for name, keys in (floors or {}).items():
        for key, floor in keys.items():
            value = metrics.get(name, {}).get(key)
            if value is None:
                broken.append(f"{where}: {name} {key} is missing (floor {floor})")
            elif value < floor:
                broken.append(f"{where}: {name} {key} = {value}, below its floor {floor}")
    return broken


def write_baseline(root: Path, path: Path) -> dict:
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True).stdout.strip()
    baseline = {"written_by": "seepp check --update, after seepp repro --profile ci", "commit": commit,
                "metrics": read_metrics(root)}
    path.write_text(json.dumps(baseline, indent=2, sort_keys=True) + "\n")
    return baseline


def check(root: Path, baseline_path: Path, floors_path: Path) -> tuple[list[dict], list[str]]:
    """-> (the diff against the baseline, the broken floors)."""
    if not baseline_path.is_file() or not floors_path.is_file():
        raise SeeppError(f"no {baseline_path} or {floors_path}: run the ci profile, then `seepp check --update`")
    current = read_metrics(root)
    floors = yaml.safe_load(floors_path.read_text()) or {}
    broken = broken_floors(floors.get("ci"), current, "this run")
    broken += broken_floors(floors.get("committed"), read_metrics(root, "HEAD"), "committed results (HEAD)")
    return diff(json.loads(baseline_path.read_text())["metrics"], current), broken
