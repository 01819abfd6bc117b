"""The Parquet schemas of the dataset: the one place their columns are defined.

Raw shards (written by `render`) and manifests (written by `manifest`) share them; the
manifest's videos table adds the split columns.
"""

from __future__ import annotations

import pyarrow as pa

from seepp.core.errors import SeeppError

INDEX_FILE = "index.json"  # data/raw's table of contents: the shards, their videos, their hashes

OBJECT = pa.struct([("letter", pa.string()), ("color", pa.string()),
                    ("x", pa.float64()), ("y", pa.float64()), ("yaw", pa.float64())])
CSM = pa.struct([("verb", pa.string()), ("object", pa.string()),
                 ("relation", pa.string()), ("reference", pa.string())])
BOARD_POSE = pa.struct([("x", pa.float64()), ("y", pa.float64()), ("yaw", pa.float64())])
SLOT = pa.struct([("letter", pa.string()), ("color", pa.string())])  # both null: empty slot

RAW_VIDEOS = pa.schema([
    ("video_id", pa.string()),
    ("word", pa.string()),
    ("task", pa.string()),
    ("objects", pa.list_(OBJECT)),
    ("board_pose", BOARD_POSE),
    ("plan", pa.list_(pa.string())),
    ("plan_csm", pa.list_(CSM)),
    ("n_frames", pa.int32()),
    ("rejected", pa.int32()),  # episodes sampled for this video that failed the check
])

VIDEOS = RAW_VIDEOS.append(pa.field("split_random", pa.string())).append(pa.field("split_unseen", pa.string()))

FRAMES = pa.schema([
    ("video_id", pa.string()),
    ("frame_index", pa.int32()),
    ("keyframe_index", pa.int8()),  # 0 initial, k after action k; null on dense-only frames
    ("action_index", pa.int8()),  # 0-3: the action under way or just finished; null on frame 0
    ("action", pa.string()),  # that action's text; null on frame 0
    ("image_png", pa.binary()),
    ("board", pa.list_(SLOT)),  # ground truth from the simulator, left to right
])


def check_schema(table: pa.Table, schema: pa.Schema, name: str) -> None:
    if not table.schema.equals(schema):
        raise SeeppError(f"{name}: columns do not match the schema (got {table.schema.names})")
