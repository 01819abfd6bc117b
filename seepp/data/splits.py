"""The `split` param: which side of which split a training or evaluation stage sees."""

from __future__ import annotations

from seepp.core.errors import SeeppError
from seepp.core.registry import SPLITS


def split_name(params: dict) -> str:
    split = params.get("split")
    if split not in SPLITS:
        raise SeeppError(f"params: split must be one of {', '.join(SPLITS)}, got {split!r}")
    return split


def train_test(videos: list[dict], split: str) -> tuple[list[dict], list[dict]]:
    column = f"split_{split}"
    return [v for v in videos if v[column] == "train"], [v for v in videos if v[column] == "test"]
