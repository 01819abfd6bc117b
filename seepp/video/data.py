"""Training sequences from the manifests: every PNG decoded once, kept as uint8.

`keyframe` mode: the 5 keyframes of a video (initial, then one per action), one step per
action. `dense` mode: every frame, each step labelled with the action under way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import torch

from seepp.core.errors import SeeppError
from seepp.core.grammar import CSMLabel
from seepp.core.registry import MODES
from seepp.data.frames import decode_frames


@dataclass
class Sequences:
    video_ids: list[str]
    frames: torch.Tensor  # [N, T, 3, 64, 64] uint8
    tasks: list[str]
    labels: list[list[CSMLabel]]  # [N][T-1]: the action that leads to frame t+1
    videos: list[dict]  # their manifest rows

    def __len__(self) -> int:
        return len(self.video_ids)

    def scene_state(self):
        """The simulator's geometry of every keyframe (ecsm_copy's extra supervision)."""
        from seepp.video.scene_state import scene_state

        return scene_state(self.videos, self.frames.shape[-1])


def step_labels(video: dict, action_index: list[int]) -> list[CSMLabel]:
    return [CSMLabel(**video["plan_csm"][a]) for a in action_index]


def read_sequences(frames: pa.Table, videos: list[dict], mode: str) -> Sequences:
    """The sequences of `videos` (manifest rows) from the frames table."""
    if mode not in MODES:
        raise SeeppError(f"video.mode must be one of {', '.join(MODES)}, got {mode!r}")
    if not videos:
        raise SeeppError("no videos to train or test on (is the split's side empty?)")
    mask = pc.is_in(frames["video_id"], pa.array([v["video_id"] for v in videos]))
    if mode == "keyframe":
        mask = pc.and_(mask, pc.is_valid(frames["keyframe_index"]))
    rows = frames.filter(mask).select(["video_id", "frame_index", "action_index", "image_png"]).to_pydict()
    by_video: dict[str, list[int]] = {}
    for i, video_id in enumerate(rows["video_id"]):
        by_video.setdefault(video_id, []).append(i)
    lengths = {len(rows_of) for rows_of in by_video.values()}
    if len(lengths) != 1 or len(by_video) != len(videos):
        raise SeeppError(f"videos have differing frame counts ({sorted(lengths)}) or missing frames")
    order, labels = [], []
    for video in videos:
        rows_of = sorted(by_video[video["video_id"]], key=lambda i: rows["frame_index"][i])
        order += rows_of
        labels.append(step_labels(video, [rows["action_index"][i] for i in rows_of[1:]]))
    pixels = decode_frames([rows["image_png"][i] for i in order])
    length = lengths.pop()
    frames_tensor = torch.from_numpy(pixels).view(len(videos), length, *pixels.shape[1:]).permute(0, 1, 4, 2, 3)
    return Sequences([v["video_id"] for v in videos], frames_tensor.contiguous(), [v["task"] for v in videos], labels,
                     videos)


def to_float(frames: torch.Tensor) -> torch.Tensor:
    return frames.float().div_(255.0)


def to_uint8(frames: torch.Tensor) -> np.ndarray:
    """[..., 3, H, W] in [0, 1] -> [..., H, W, 3] uint8."""
    return (frames.clamp(0, 1) * 255).round().byte().movedim(-3, -1).cpu().numpy()


def video_frames(video: dict, manifests, mode: str) -> np.ndarray:
    """One dataset video's frames in a model's mode, [T, 64, 64, 3] uint8, from the manifests."""
    from seepp.data.manifest import read_frames

    return read_sequences(read_frames(manifests, video["video_id"]), [video], mode).frames[0].permute(0, 2, 3, 1).numpy()
