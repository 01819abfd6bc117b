"""params.yaml's one loader: typed sections with defaults and docs, every profile checked
through every section, and an unknown key anywhere stopping a stage with one line."""

import copy
import os
import subprocess
import sys
from dataclasses import fields, is_dataclass

import pytest
import yaml

from seepp.core.errors import SeeppError
from seepp.core.numbers import flatten
from seepp.core.params import Params, check_params, defaults, load_params, params_yaml
from seepp.experiments import profiles
from tests.conftest import REPO


def test_params_yaml_holds_the_defaults(default_params):
    """The dataclasses' defaults are the default profile; params.yaml writes the same values out."""
    assert default_params == defaults()
    assert check_params(default_params) == Params()


def options(cls=Params, where=""):
    """(dotted key, field) of every option of params.yaml, sections walked into."""
    for f in fields(cls):
        if f.metadata.get("top_level"):
            continue
        key = f"{where}.{f.name}" if where else f.name
        if is_dataclass(f.default):
            yield from options(type(f.default), key)
        else:
            yield key, f


def test_every_field_has_a_doc():
    def walk(cls):
        for f in fields(cls):
            assert f.metadata.get("doc"), f"{cls.__name__}.{f.name} has no doc"
            if is_dataclass(f.default):
                walk(type(f.default))
    walk(Params)


def test_the_schema_holds_fields_and_checks_so_a_stage_reads_only_values_dvc_tracks():
    """seepp/core/params.py is no code dep of the stages (seepp.experiments.deps.SCHEMA) but of those whose
    results its code decides: a method or property beyond the checks would be logic a result hangs on."""
    from seepp.experiments.deps import SCHEMA_LOGIC

    def members(cls):
        own = {name for name, value in vars(cls).items() if callable(value) or isinstance(value, property)}
        found = {f"{cls.__name__}.{name}" for name in own - {"__post_init__", "__init__", "__repr__", "__eq__",
                                                                "__hash__", "__setattr__", "__delattr__"}}
        for f in fields(cls):
            if is_dataclass(f.default):
                found |= members(type(f.default))
        return found

    assert members(Params) == {"VideoParams.run_epochs"}  # used by the video training alone
    assert SCHEMA_LOGIC == ("stages/params.py", "stages/train.py")


def test_params_yaml_is_written_from_the_options_with_their_docs_as_comments():
    text = (REPO / "params.yaml").read_text()
    assert text == params_yaml(), "params.yaml differs from seepp.core.params.params_yaml(): write it from there"
    for key, f in options():
        assert f"{key.split('.')[-1]}: " in text and f"# {f.metadata['doc']}" in text, key
    assert load_params(REPO / "params.yaml") == Params()


def _set(params: dict, key: str, value):
    *parents, last = key.split(".")
    node = params
    for part in parents:
        node = node.setdefault(part, {})
    node[last] = value


@pytest.mark.parametrize("key, f", [(k, f) for k, f in options() if {"low", "high", "above", "choices"} & set(f.metadata)],
                         ids=lambda item: item if isinstance(item, str) else "")
def test_every_bounded_option_refuses_a_value_outside_its_range(default_params, key, f):
    """One range check for every section: each bound an option declares is enforced, with the key named."""
    meta = f.metadata
    if "choices" in meta:
        bad = "no-such-choice"
    elif "above" in meta:
        bad = meta["above"]
    elif "low" in meta:
        bad = meta["low"] - 1
    else:
        bad = meta["high"] * 2 + 1
    if isinstance(f.default, tuple):
        bad = [bad]
    elif isinstance(f.default, float) and not isinstance(bad, str):
        bad = float(bad)
    params = copy.deepcopy(default_params)
    _set(params, key, bad)
    with pytest.raises(SeeppError, match="^params: " + key.replace(".", r"\.") + " must be"):
        check_params(params)


@pytest.mark.parametrize("name", profiles.available() or ["(none)"])
def test_every_profile_loads_through_every_section(default_params, name):
    changes = profiles.overrides(name, REPO / "profiles")
    params = profiles.applied(default_params, changes)
    checked = check_params(params)
    # the profile's own values are the ones read (not the defaults)
    for key, value in flatten(changes).items():
        read = checked
        for part in key.split("."):
            read = getattr(read, part)
        assert read == (tuple(value) if isinstance(value, list) else value), key


@pytest.mark.parametrize("path, value, message", [
    ("video.rnn_sise", 64, "unknown key video.rnn_sise; did you mean video.rnn_size?"),
    ("vidoe.rnn_size", 64, "unknown key vidoe; did you mean video?"),
    ("text_encoder.glyph_clip.stepz", 3,
     "unknown key text_encoder.glyph_clip.stepz; did you mean text_encoder.glyph_clip.steps?"),
    ("planner.learning_rate", -0.1, "planner.learning_rate must be positive"),
    ("ocr.epochs", "ten", "ocr.epochs must be int, got 'ten'"),
    ("ocr.epochs", True, "ocr.epochs must be int, got True"),
    ("seed", -1, "seed must be >= 0"),
    ("split", "randon", "split must be one of random, unseen"),
    ("model", "gpt4", "model must be one of"),
    ("data.colors", "red", "data.colors must be a list"),
])
def test_a_bad_key_or_value_is_one_line_naming_it(default_params, path, value, message):
    params = copy.deepcopy(default_params)
    _set(params, path, value)
    with pytest.raises(SeeppError, match="^params: " + message.replace("?", r"\?").replace("(", r"\(")):
        check_params(params)


@pytest.mark.slow
def test_a_typo_set_with_dvc_exp_run_stops_the_stage_at_once(tmp_path, default_params):
    """`dvc exp run -S video.rnn_sise=64` writes the key into params.yaml; the stage must not train on the defaults."""
    params = copy.deepcopy(default_params)
    params["video"]["rnn_sise"] = 64
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    for stage in ("render", "train"):
        result = subprocess.run([sys.executable, "-m", f"stages.{stage}"], cwd=tmp_path, capture_output=True, text=True,
                                timeout=120, env={**os.environ, "PYTHONPATH": str(REPO)})  # as dvc runs it, from here
        assert result.returncode == 2 and "Traceback" not in result.stderr
        assert result.stderr.strip().splitlines() == [
            "error: params: unknown key video.rnn_sise; did you mean video.rnn_size?"]
        assert sorted(p.name for p in tmp_path.iterdir()) == ["params.yaml"]  # nothing written
