"""What MLflow's sqlite store needs beyond MLflow: a store that moved keeps finding its artifacts, and each
stage's data inputs named as MLflow datasets by the md5s DVC recorded for them.

MLflow writes every artifact location as an absolute URI (mlflow#7670), so a clone copied or moved with
its `mlflow.db` and `mlruns/` would read, and write, the artifacts of the clone that made them.
`rehome_store` rewrites those locations to the `mlruns/` beside the store before a stage or `seepp ui`
opens it: artifacts are, in effect, relative to the store. It edits MLflow's own tables, which the
pinned major version (pyproject.toml) keeps stable; tests/test_tracking.py checks it on that version.
"""

from __future__ import annotations

import hashlib
import sqlite3
from pathlib import Path

import yaml

# (table, column) holding an artifact location, in MLflow 3's sqlite schema
LOCATION_COLUMNS = (("experiments", "artifact_location"), ("runs", "artifact_uri"),
                    ("logged_models", "artifact_location"), ("model_versions", "source"),
                    ("model_versions", "storage_location"))


def rehome_store(database: Path, experiment: str) -> str | None:
    """Every artifact location under the `mlruns/` that `experiment` was made beside, moved to the one beside
    `database`; -> the old folder when it moved, else None (a fresh store, or one that never moved)."""
    here = database.resolve().parent / "mlruns"
    if not database.is_file():
        return None
    with sqlite3.connect(database) as store:
        try:
            row = store.execute("SELECT artifact_location FROM experiments WHERE name = ?", (experiment,)).fetchone()
        except sqlite3.Error:  # no schema yet: MLflow makes it
            return None
        if row is None or not row[0].startswith("file://") or not row[0].endswith("/mlruns"):
            return None
        old = Path(row[0][len("file://"):])
        if old == here:
            return None
        # as URIs (file:///old/mlruns/...) and as plain paths (MLflow's Default experiment: /old/mlruns/0)
        for before, after in ((old.as_uri(), here.as_uri()), (str(old), str(here))):
            for table, column in LOCATION_COLUMNS:
                store.execute(f"UPDATE {table} SET {column} = ? || substr({column}, ?) "  # noqa: S608 (names fixed)
                              f"WHERE substr({column}, 1, ?) = ? AND substr({column}, ?, 1) IN ('', '/')",
                              (after, len(before) + 1, len(before), before, len(before) + 1))
    return str(old)


def stage_inputs(root: Path, stage: str) -> list[tuple[str, str]]:
    """(path, md5) of each folder or file under data/ that the DVC stage depends on: the md5 DVC recorded in
    dvc.lock for the stage that wrote it (which ran before this one), or a file's own md5 (DVC's, for a
    file) where it is part of another stage's output; [] outside a DVC pipeline. The params marker, the
    same bytes for every valid params.yaml, is no dataset."""
    try:
        stages = yaml.safe_load((root / "dvc.yaml").read_text())["stages"]
        lock = yaml.safe_load((root / "dvc.lock").read_text()).get("stages", {}) if (root / "dvc.lock").is_file() else {}
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError):
        return []
    deps = [next(iter(dep)) if isinstance(dep, dict) else dep for dep in (stages.get(stage) or {}).get("deps", [])]
    written = {out["path"]: out.get("md5", "") for entry in lock.values() if isinstance(entry, dict)
               for out in entry.get("outs", [])}
    found = []
    for dep in deps:
        if not dep.startswith("data/") or dep == "data/params.checked":
            continue
        if written.get(dep):
            found.append((dep, written[dep]))
        elif (root / dep).is_file():
            found.append((dep, hashlib.md5((root / dep).read_bytes()).hexdigest()))
    return found
