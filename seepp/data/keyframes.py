"""Rendered frames with their ground truth: the board, the scene, and where each letter is in the image.

The OCR trains on these and the glyph CLIP is scored on their crops. Where a letter or a slot
appears comes from the manifests' poses through the camera (`seepp.sim.camera`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from seepp.core.errors import SeeppError
from seepp.core.grammar import N_SLOTS, Obj
from seepp.data.frames import MODEL_SIZE, decode_frames
from seepp.data.manifest import video_objects
from seepp.sim.camera import object_pixels, slot_pixels


@dataclass
class FrameSet:
    """Decoded frames with their ground truth."""

    images: np.ndarray  # [n, 64, 64, 3] uint8
    boards: list[list[dict]]  # the manifests' board column
    scenes: list[list[Obj]]  # the objects of each frame's video
    keyframe: np.ndarray  # [n] bool: the arm is home and every letter is where the manifests say
    slot_pixels: np.ndarray  # [n, 4, 2]: where the board's slots are (training targets only)
    off_board: list[list[tuple[Obj, float, float]]]  # keyframes: the letters not yet placed, and where
    video_ids: list[str]  # each frame's video
    keyframe_index: list[int | None]  # 0..4 on keyframes, None on frames between them

    def __len__(self) -> int:
        return len(self.images)


def frame_set(frames: pa.Table, videos: list[dict], keyframes_only: bool = False) -> FrameSet:
    """The frames of `videos` (manifest rows), all of them or the keyframes only."""
    if not videos:
        raise SeeppError("no videos to read frames from (is the split's side empty?)")
    mask = pc.is_in(frames["video_id"], pa.array([v["video_id"] for v in videos]))
    if keyframes_only:
        mask = pc.and_(mask, pc.is_valid(frames["keyframe_index"]))
    chosen = frames.filter(mask)
    by_id = {v["video_id"]: v for v in videos}
    ids, boards, keyframe_index = (chosen[c].to_pylist() for c in ("video_id", "board", "keyframe_index"))
    keyframe = np.array([k is not None for k in keyframe_index])
    scenes, off_board = [], []
    for vid, board, is_key in zip(ids, boards, keyframe):
        video = by_id[vid]
        objects = video_objects(video)
        placed = {(c["color"], c["letter"]) for c in board if c["letter"] is not None}
        where = object_pixels(video["objects"], MODEL_SIZE)
        scenes.append(objects)
        off_board.append([(obj, float(r), float(c)) for obj, (r, c) in zip(objects, where)
                          if is_key and (obj.color, obj.letter) not in placed])
    slots = {vid: slot_pixels(by_id[vid]["board_pose"], MODEL_SIZE) for vid in set(ids)}
    return FrameSet(decode_frames(chosen["image_png"].to_pylist()), boards, scenes, keyframe,
                    np.stack([slots[vid] for vid in ids]).reshape(-1, N_SLOTS, 2), off_board, ids, keyframe_index)
