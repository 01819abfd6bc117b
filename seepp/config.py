"""params.yaml: reading it, and checking each section before any work starts."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from seepp.errors import SeeppError
from seepp.language.grammar import COLORS, LETTERS

PARAMS_FILE = Path("params.yaml")
# The pipeline's fixed paths (dvc.yaml names the same ones).
RAW_DIR = Path("data/raw")
MANIFEST_DIR = Path("data/manifests")
DATA_METRICS = Path("metrics/data.json")
SPLITS = ("random", "unseen")


def load_params(path: Path = PARAMS_FILE) -> dict:
    try:
        params = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise SeeppError(f"params file not found: {path}") from None
    except yaml.YAMLError as error:
        raise SeeppError(f"{path} is not valid YAML: {str(error).splitlines()[0]}") from None
    if not isinstance(params, dict):
        raise SeeppError(f"{path} must be a mapping of sections")
    return params


def section(params: dict, name: str) -> dict:
    value = params.get(name)
    if not isinstance(value, dict):
        raise SeeppError(f"params: missing section {name!r}")
    return value


def require(mapping: dict, name: str, kind, where: str):
    """mapping[name], which must be of `kind` (an int is accepted as a float)."""
    if name not in mapping:
        raise SeeppError(f"params: missing {where}.{name}")
    value = mapping[name]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise SeeppError(f"params: {where}.{name} must be {kind.__name__}, got {value!r}")
    return value


@dataclass(frozen=True)
class DataParams:
    seed: int
    n_videos: int
    n_words: int
    word_list: str
    colors: tuple[str, ...]
    unseen_letters: tuple[str, ...]
    random_test_fraction: float
    unseen_word_fraction: float

    @classmethod
    def from_params(cls, params: dict) -> DataParams:
        data = section(params, "data")
        get = lambda name, kind: require(data, name, kind, "data")  # noqa: E731
        seed = require(params, "seed", int, "params")
        n_videos, n_words = get("n_videos", int), get("n_words", int)
        if n_videos <= 0:
            raise SeeppError(f"params: data.n_videos must be positive, got {n_videos}")
        if not 0 < n_words <= n_videos:
            raise SeeppError(f"params: data.n_words must be in 1..n_videos ({n_videos}), got {n_words}")
        colors = tuple(get("colors", list))
        unknown = [c for c in colors if c not in COLORS]
        if unknown:
            raise SeeppError(f"params: unknown colors {unknown}; known: {', '.join(COLORS)}")
        if not colors or len(set(colors)) != len(colors):
            raise SeeppError(f"params: data.colors must be distinct and not empty, got {list(colors)}")
        unseen = tuple(str(ch) for ch in get("unseen_letters", list))
        if len(unseen) != 4 or len(set(unseen)) != 4 or not all(ch in LETTERS for ch in unseen):
            raise SeeppError(f"params: data.unseen_letters must be 4 distinct capital letters, got {list(unseen)}")
        fractions = {}
        for name in ("random_test_fraction", "unseen_word_fraction"):
            fractions[name] = get(name, float)
            if not 0.0 < fractions[name] < 1.0:
                raise SeeppError(f"params: data.{name} must be between 0 and 1, got {fractions[name]}")
        return cls(seed, n_videos, n_words, get("word_list", str), colors, unseen, **fractions)


@dataclass(frozen=True)
class RenderParams:
    image_size: int
    frames_per_action: int
    videos_per_shard: int

    @classmethod
    def from_params(cls, params: dict) -> RenderParams:
        render = section(params, "render")
        values = {name: require(render, name, int, "render") for name in ("image_size", "frames_per_action", "videos_per_shard")}
        if not 32 <= values["image_size"] <= 1024:
            raise SeeppError(f"params: render.image_size must be in 32..1024, got {values['image_size']}")
        if not 1 <= values["frames_per_action"] <= 30:
            raise SeeppError(f"params: render.frames_per_action must be in 1..30, got {values['frames_per_action']}")
        if values["videos_per_shard"] < 1:
            raise SeeppError(f"params: render.videos_per_shard must be positive, got {values['videos_per_shard']}")
        return cls(**values)
