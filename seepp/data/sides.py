"""Fresh scenes beside the dataset (the `sides` stage): each split's validation side, the judge's
training scenes, and the OCR's own scenes of the unseen letters.

The paper's train and test sides stay as they are (data/raw, byte for byte); these are rendered
from seed streams of their own, so no scene here is a training or test scene of either split:
- validation_random, validation_unseen: the words of each split's test side (drawn with their
  multiplicity), new scenes of them. Every choice is made here; the test side is read only to report.
- judge: words outside the dataset (never a test or validation word), the dataset's share of
  them holding an unseen letter, distractors of any letter, so the judge sees all 26.
- reader: words outside the dataset holding an unseen letter: where the OCR (the loop's reader)
  learns F, J, Q, X now that it trains on no test scene of either split.
"""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa

from seepp.core.errors import SeeppError
from seepp.data.keyframes import frame_set
from seepp.data.manifest import read_frames, read_videos

SIDES = ("validation_random", "validation_unseen", "judge", "reader")  # data/sides/NAME, rendered by side_render
SIDE_LABEL = "fresh"  # the split columns of a side's videos: on no side of either split


def validation_side(split: str) -> str:
    return f"validation_{split}"


def side_videos(sides_dir: Path, side: str) -> tuple[list[dict], pa.Table]:
    """A rendered side's videos (manifest rows) and frames."""
    folder = Path(sides_dir) / side
    if not folder.is_dir():
        raise SeeppError(f"{folder} is missing: run the sides stage (dvc repro sides)")
    return read_videos(folder).to_pylist(), read_frames(folder)


def validation_keyframes(sides_dir: Path, splits: tuple[str, ...] = ("random", "unseen")):
    """The keyframes of the validation sides of `splits`, as one FrameSet."""
    parts = [side_videos(sides_dir, validation_side(split)) for split in splits]
    return frame_set(pa.concat_tables([frames for _, frames in parts]), [v for videos, _ in parts for v in videos],
                     keyframes_only=True)
