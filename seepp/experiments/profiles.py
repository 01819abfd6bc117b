"""Profiles: named sets of param overrides (profiles/NAME.yaml), applied by DVC itself.

`seepp repro --profile ci` becomes `dvc exp run -S data.n_videos=24 -S ...` in the profile's own
workspace (seepp.experiments.workspaces), so the profile's values land in that workspace's
params.yaml, dvc.lock and experiment, like any other, and never in the clone's.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import yaml

from seepp.core.errors import SeeppError
from seepp.core.numbers import flatten
from seepp.core.paths import PROFILES_DIR


def available(profiles_dir: Path = PROFILES_DIR) -> list[str]:
    return sorted(p.stem for p in Path(profiles_dir).glob("*.yaml"))


def overrides(name: str, profiles_dir: Path = PROFILES_DIR) -> dict:
    """A profile's keys, nested as in params.yaml. A profile is a name from profiles/, never a path: anything
    else (`../params`, an empty name) is refused in one line that lists the profiles there are."""
    names = available(profiles_dir)
    if name not in names:
        raise SeeppError(f"no profile {name!r}: a profile is one of the names in {profiles_dir}/ "
                         f"({', '.join(names) or 'none'})")
    try:
        changes = yaml.safe_load((Path(profiles_dir) / f"{name}.yaml").read_text())
    except yaml.YAMLError as error:
        raise SeeppError(f"profile {name}: not valid YAML: {str(error).splitlines()[0]}") from None
    if not isinstance(changes, dict) or not changes:
        raise SeeppError(f"profile {name}: holds no overrides (a mapping of params.yaml's keys)")
    return changes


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


def with_set_arguments(params: dict, arguments: list[str]) -> dict:
    """params as `dvc exp run` would leave them after the `-S key=value` (or `+key=value`, `~key`) among
    `arguments`, values read as YAML the way DVC reads them: so they can be checked before DVC runs."""
    out = copy.deepcopy(params)
    for flag, setting in zip(arguments, arguments[1:]):
        if flag not in ("-S", "--set-param"):
            continue
        key, _, text = setting.partition("=")
        *parents, last = key.lstrip("+~").split(".")
        node = out
        for part in parents:
            node = node.setdefault(part, {}) if isinstance(node, dict) else {}
        if key.startswith("~"):
            node.pop(last, None)
        else:
            node[last] = yaml.safe_load(text) if text else None
    return out
