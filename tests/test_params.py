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
from seepp.core.params import Params, Section, check_params, defaults
from seepp.experiments import profiles
from tests.conftest import REPO

SECTIONS = Section.__subclasses__()


def test_params_yaml_holds_the_defaults(default_params):
    """The dataclasses' defaults are the default profile; params.yaml writes the same values out."""
    assert default_params == defaults()
    assert check_params(default_params) == Params()


def test_every_field_has_a_doc():
    def walk(cls):
        for f in fields(cls):
            assert f.metadata.get("doc"), f"{cls.__name__}.{f.name} has no doc"
            if is_dataclass(f.default):
                walk(type(f.default))
    walk(Params)
    assert {cls.PATH for cls in SECTIONS} >= {"data", "render", "planner", "ocr", "text_encoder",
                                              "text_encoder.glyph_clip", "video", "video.copy", "evaluate"}


@pytest.mark.parametrize("name", profiles.available() or ["(none)"])
def test_every_profile_loads_through_every_section(default_params, name):
    changes = profiles.overrides(name, REPO / "profiles")
    params = profiles.applied(default_params, changes)
    checked = check_params(params)
    for cls in SECTIONS:
        value = checked
        for part in cls.PATH.split("."):
            value = getattr(value, part)
        assert cls.from_params(params) == value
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
    *parents, last = path.split(".")
    node = params
    for part in parents:
        node = node.setdefault(part, {})
    node[last] = value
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
