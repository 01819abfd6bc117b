"""Profiles: named sets of param overrides (profiles/NAME.yaml), applied by DVC itself.

`seepp repro --profile ci` becomes `dvc exp run -S data.n_videos=24 -S ...`, so the
profile's values land in params.yaml, dvc.lock and the experiment, like any other.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import yaml

from seepp.core.errors import SeeppError
from seepp.core.numbers import flatten
from seepp.core.paths import PROFILES_DIR


def available() -> list[str]:
    return sorted(p.stem for p in PROFILES_DIR.glob("*.yaml"))


def overrides(name: str, profiles_dir: Path = PROFILES_DIR) -> dict:
    """A profile's keys, nested as in params.yaml."""
    path = Path(profiles_dir) / f"{name}.yaml"
    if not path.is_file():
        raise SeeppError(f"no profile {name!r}; available: {', '.join(available()) or 'none'}")
    return yaml.safe_load(path.read_text()) or {}


def applied(params: dict, changes: dict) -> dict:
    """params with `changes` merged in key by key, as `dvc exp run -S` writes them into params.yaml."""
    out = copy.deepcopy(params)
    for key, value in changes.items():
        out[key] = applied(out.get(key) or {}, value) if isinstance(value, dict) else value
    return out


def set_arguments(name: str) -> list[str]:
    """The `-S key=value` arguments of a profile (values in YAML flow style, as DVC parses them)."""
    arguments = []
    for key, value in flatten(overrides(name)).items():
        text = value if isinstance(value, str) else json.dumps(value)
        arguments += ["-S", f"{key}={text}"]
    return arguments


def profile_of(params: dict) -> str | None:
    """The profile whose every override `params` holds (the first, by name), or None: which one a
    workspace's params.yaml, and so its models, came from."""
    flat = flatten(params)
    for name in available():
        changes = flatten(overrides(name))
        if changes and all(flat.get(key) == value for key, value in changes.items()):
            return name
    return None
