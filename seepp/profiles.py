"""Profiles: named sets of param overrides (profiles/NAME.yaml), applied by DVC itself.

`seepp repro --profile ci` becomes `dvc exp run -S data.n_videos=24 -S ...`, so the
profile's values land in params.yaml, dvc.lock and the experiment, like any other.
"""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from seepp.errors import SeeppError

PROFILES_DIR = Path("profiles")


def available() -> list[str]:
    return sorted(p.stem for p in PROFILES_DIR.glob("*.yaml"))


def _flatten(tree: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def set_arguments(name: str) -> list[str]:
    """The `-S key=value` arguments of a profile (values in YAML flow style, as DVC parses them)."""
    path = PROFILES_DIR / f"{name}.yaml"
    if not path.is_file():
        raise SeeppError(f"no profile {name!r}; available: {', '.join(available()) or 'none'}")
    overrides = _flatten(yaml.safe_load(path.read_text()) or {})
    arguments = []
    for key, value in overrides.items():
        text = value if isinstance(value, str) else json.dumps(value)
        arguments += ["-S", f"{key}={text}"]
    return arguments
