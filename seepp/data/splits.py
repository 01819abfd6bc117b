"""The `split` param: which side of which split a training or evaluation stage sees."""

from __future__ import annotations

def train_test(videos: list[dict], split: str) -> tuple[list[dict], list[dict]]:
    """The split's training and test videos (params checked `split` against seepp.core.registry.SPLITS)."""
    column = f"split_{split}"
    return [v for v in videos if v[column] == "train"], [v for v in videos if v[column] == "test"]
