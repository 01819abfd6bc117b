"""How a params section is declared and read: each option's default, doc and bounds in one `option()`
field, one range check for every section, and a YAML mapping parsed into the typed dataclasses with
one line naming the first wrong key. The sections themselves are in seepp.core.params."""

from __future__ import annotations

import difflib
import types
import typing
from dataclasses import MISSING, field, fields, is_dataclass
from pathlib import Path

import yaml

from seepp.core.errors import SeeppError
from seepp.core.paths import PARAMS_FILE


def option(default, doc: str, *, low=None, high=None, above=None, choices=None):
    """A params option: its default, its one-line doc, and the values it may take (`low` and `high`
    inclusive, `above` exclusive, or one of `choices`; for a list, each item), which `check_range`
    enforces in every section alike."""
    bounds = {"low": low, "high": high, "above": above, "choices": choices}
    return field(default=default, metadata={"doc": doc, **{k: v for k, v in bounds.items() if v is not None}})


def top_level(default, doc: str):
    """A field a section takes from params.yaml's top level (the seed, the model), not from its own keys."""
    return field(default=default, metadata={"doc": doc, "top_level": True})


def fail(message: str):
    raise SeeppError(f"params: {message}")


def check_range(name: str, value, bounds: dict) -> None:
    """The one range check: `value`, or each item of a list, within an option's bounds; else one line."""
    low, high, above = bounds.get("low"), bounds.get("high"), bounds.get("above")
    for item in value if isinstance(value, tuple) else (value,):
        if "choices" in bounds and item not in bounds["choices"]:
            fail(f"{name} must be one of {', '.join(map(str, bounds['choices']))}, got {item!r}")
        if above is not None and not item > above:
            fail(f"{name} must be {'positive' if above == 0 else f'above {above}'}, got {item}")
        if low is not None and high is not None and not low <= item <= high:
            fail(f"{name} must be in {low}..{high}, got {item}")
        if low is not None and high is None and item < low:
            fail(f"{name} must be {'positive' if low == 1 else f'>= {low}'}, got {item}")


def _unknown_key(where: str, key: str, known: list[str]):
    name = f"{where}.{key}" if where else str(key)
    nearest = difflib.get_close_matches(str(key), known, n=1, cutoff=0.5)
    hint = f"; did you mean {where + '.' if where else ''}{nearest[0]}?" if nearest else f"; known: {', '.join(known)}"
    fail(f"unknown key {name}{hint}")


def coerce(value, kind, name: str, top: dict):
    """value as `kind` (a dataclass section, int, float, bool, str, X | None, tuple[X, ...])."""
    if is_dataclass(kind):
        return parse(kind, value, name, top)
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return coerce(value, inner, name, top)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            fail(f"{name} must be a list, got {value!r}")
        return tuple(coerce(item, args[0], f"{name}[{i}]", top) for i, item in enumerate(value))
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if not isinstance(value, kind) or (kind in (int, float) and isinstance(value, bool)):
        fail(f"{name} must be {kind.__name__}, got {value!r}")
    return value


def parse(cls, mapping, where: str, top: dict):
    if not isinstance(mapping, dict):
        fail(f"{where or 'the file'} must be a mapping of keys, got {mapping!r}")
    own = [f for f in fields(cls) if not f.metadata.get("top_level")]
    for key in mapping:
        if key not in {f.name for f in own}:
            _unknown_key(where, key, [f.name for f in own])
    hints = typing.get_type_hints(cls)
    values = {}
    for f in fields(cls):
        name = f"{where}.{f.name}" if where else f.name
        if f.metadata.get("top_level"):
            values[f.name] = top[f.name]
        elif f.name in mapping:
            values[f.name] = coerce(mapping[f.name], hints[f.name], name, top)
        else:
            values[f.name] = f.default if f.default is not MISSING else f.default_factory()
            if is_dataclass(values[f.name]):  # a section left out: its defaults, with this file's top-level values
                values[f.name] = parse(hints[f.name], {}, name, top)
        if values[f.name] is not None:
            check_range(name, values[f.name], f.metadata)
    return cls(**values)


def read_params_file(path: Path = PARAMS_FILE) -> dict:
    """params.yaml as the mapping it holds, unchecked (profiles apply their overrides to it); one line if
    it is missing, not text, not YAML or empty."""
    try:
        params = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise SeeppError(f"params file not found: {path}") from None
    except UnicodeDecodeError:
        raise SeeppError(f"{path} is not UTF-8 text") from None
    except yaml.YAMLError as error:
        raise SeeppError(f"{path} is not valid YAML: {str(error).splitlines()[0]}") from None
    if not isinstance(params, dict):
        raise SeeppError(f"{path} holds no params (a mapping of sections), got {params!r}")
    return params


def as_mapping(value) -> dict:
    """A section (or the whole Params) as params.yaml writes it: lists for tuples, top-level fields left out."""
    def plain(item):
        if is_dataclass(item):
            return {f.name: plain(getattr(item, f.name)) for f in fields(item) if not f.metadata.get("top_level")}
        return list(item) if isinstance(item, tuple) else item
    return plain(value)


def options_yaml(params, header: list[str]) -> str:
    """A params dataclass as YAML: every option's value, its doc as its comment, after the `header` lines."""
    lines = list(header)

    def write(section, indent: str):
        for f in fields(section):
            if f.metadata.get("top_level"):
                continue
            value = getattr(section, f.name)
            if is_dataclass(value):
                lines.extend(([""] if not indent else []) + [f"{indent}{f.name}:  # {f.metadata['doc']}"])
                write(value, indent + "  ")
            else:
                text = yaml.safe_dump({f.name: list(value) if isinstance(value, tuple) else value},
                                      default_flow_style=True, width=10_000).strip().removeprefix("{").removesuffix("}")
                lines.append(f"{indent}{text}  # {f.metadata['doc']}")
    write(params, "")
    return "\n".join(lines) + "\n"
