"""The `manifest` stage: raw shards -> videos.parquet and frames.parquet, with splits.

Splits (DESIGN.md, "Splits"):
- random: videos shuffled; a `random_test_fraction` share of them is the test side.
- unseen: a video is on the test side exactly when its word holds an unseen letter;
  render kept those letters out of every other scene, distractors included.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from seepp.core.errors import SeeppError
from seepp.core.files import file_sha256
from seepp.core.grammar import Obj
from seepp.core.params import DataParams
from seepp.data import schemas

VIDEOS_FILE, FRAMES_FILE = "videos.parquet", "frames.parquet"
_SPLIT_SALT = 2


def _shard_paths(raw_dir: Path) -> tuple[dict, list[tuple[Path, Path]]]:
    index_path = raw_dir / schemas.INDEX_FILE
    try:
        index = json.loads(index_path.read_text())
    except FileNotFoundError:
        raise SeeppError(f"{index_path} is missing: run the render stage (dvc repro render)") from None
    except json.JSONDecodeError:
        raise SeeppError(f"{index_path} is corrupt: rerun the render stage") from None
    try:  # valid JSON of another shape is refused here, not met as a KeyError later
        shards = [[(shard["files"][kind]["file"], shard["files"][kind]["sha256"]) for kind in ("videos", "frames")]
                  for shard in index["shards"]]
        valid = all(isinstance(name, str) and "/" not in name and isinstance(sha, str)
                    for files in shards for name, sha in files)
    except (KeyError, TypeError):
        valid = False
    if not valid:
        raise SeeppError(f"{index_path} is not a render index (shards, their files and checksums): "
                         "rerun the render stage")
    pairs = []
    for files in shards:
        paths = []
        for name, sha in files:
            path = raw_dir / name
            if not path.is_file():
                raise SeeppError(f"missing shard {path}: rerun the render stage")
            if file_sha256(path) != sha:
                raise SeeppError(f"corrupt shard {path}: its checksum differs from {index_path}")
            paths.append(path)
        pairs.append(tuple(paths))
    return index, pairs


def _read(path: Path, schema: pa.Schema) -> pa.Table:
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as error:
        raise SeeppError(f"corrupt shard {path}: {error}") from None
    schemas.check_schema(table, schema, str(path))
    return table


def assign_splits(words: list[str], data: DataParams) -> tuple[list[str], list[str]]:
    """(split_random, split_unseen) for videos spelling `words`, in order."""
    unseen = set(data.unseen_letters)
    split_unseen = ["test" if unseen & set(word) else "train" for word in words]
    return random_split(words, data), split_unseen


def random_split(words: list[str], data: DataParams) -> list[str]:
    """The random split's side of each video, with the paper's sizes: a share of the videos on
    the test side (466 of 5154), spelling a share of the words (442 of 3368), a share of which
    (190) have no training video. Test-only words are the ones with the fewest videos (ties in
    random order); the other test words are drawn among those with a video to spare for training,
    and where too few have one, the test-only words make up the rest."""
    n = len(words)
    if n < 2:
        return ["train"] * n
    rng = np.random.default_rng([data.seed, _SPLIT_SALT])
    videos_of: dict[str, list[int]] = {}
    for i, word in enumerate(words):
        videos_of.setdefault(word, []).append(i)
    distinct = [sorted(videos_of)[i] for i in rng.permutation(len(videos_of))]
    n_test = min(n - 1, max(1, round(n * data.random_test_fraction)))
    n_words = min(n_test, max(1, round(len(distinct) * data.random_test_word_fraction)))
    n_only = min(n_words, round(len(distinct) * data.random_test_only_fraction))
    ranked = sorted(distinct, key=lambda w: len(videos_of[w]))
    only = ranked[:n_only]
    shared = [w for w in distinct if w not in set(only) and len(videos_of[w]) >= 2][:n_words - n_only]
    if len(shared) < n_words - n_only:  # too few words with a video to spare for training: the rest are test-only
        only += [w for w in ranked[n_only:] if w not in set(shared)][:n_words - n_only - len(shared)]
    spare = [w for w in shared for _ in range(len(videos_of[w]) - 2)]  # beyond one test and one training video
    extra = n_test - sum(len(videos_of[w]) for w in only) - len(shared)
    if len(shared) + len(only) < n_words or not 0 <= extra <= len(spare):
        raise SeeppError(f"params: the random split cannot put {n_test} of {n} videos and {n_words} of "
                         f"{len(distinct)} words ({n_only} only) on the test side; adjust data.random_test_*")
    n_of = {w: len(videos_of[w]) for w in only} | {w: 1 for w in shared}
    for i in rng.choice(len(spare), extra, replace=False):
        n_of[spare[i]] += 1
    sides = ["train"] * n
    for word, k in n_of.items():
        for i in rng.permutation(videos_of[word])[:k]:
            sides[int(i)] = "test"
    return sides


def _frame_digest(frames: pa.Table, digest) -> None:
    """Fold the frames' content (PNG bytes by their hash) into `digest`, row by row."""
    columns = frames.to_pydict()
    for i in range(frames.num_rows):
        row = {k: columns[k][i] for k in columns if k != "image_png"}
        row["image_sha256"] = hashlib.sha256(columns["image_png"][i]).hexdigest()
        digest.update(json.dumps(row, sort_keys=True).encode())


def side_sizes(sides_dir: Path | None) -> dict:
    """Each fresh side's videos and distinct words (seepp.data.sides), from its manifest."""
    sizes = {}
    for folder in sorted(Path(sides_dir).iterdir()) if sides_dir and Path(sides_dir).is_dir() else []:
        words = read_videos(folder, columns=["word"])["word"].to_pylist()
        sizes[folder.name] = {"videos": len(words), "words": len(set(words))}
    return sizes


def build_manifest(data: DataParams, raw_dir: Path, out_dir: Path, sides_dir: Path | None = None) -> dict:
    """Write the manifests; return the dataset's metrics (metrics/data.json), the fresh sides in
    `sides_dir` listed beside each split's train and test sides."""
    raw_dir, out_dir = Path(raw_dir), Path(out_dir)
    index, pairs = _shard_paths(raw_dir)
    if index.get("unseen_letters") != list(data.unseen_letters):
        raise SeeppError(f"{raw_dir} was rendered with unseen letters {index.get('unseen_letters')}, "
                         f"params say {list(data.unseen_letters)}: rerun the render stage")
    tmp = out_dir.with_name(out_dir.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    digest = hashlib.sha256()
    n_frames = n_keyframes = 0
    video_tables = []
    with pq.ParquetWriter(tmp / FRAMES_FILE, schemas.FRAMES) as writer:
        for videos_path, frames_path in pairs:
            video_tables.append(_read(videos_path, schemas.RAW_VIDEOS))
            frames = _read(frames_path, schemas.FRAMES)
            writer.write_table(frames)
            _frame_digest(frames, digest)
            n_frames += frames.num_rows
            n_keyframes += frames.num_rows - frames["keyframe_index"].null_count
    videos = pa.concat_tables(video_tables)
    words = videos["word"].to_pylist()
    split_random, split_unseen = assign_splits(words, data)
    videos = videos.append_column("split_random", pa.array(split_random, pa.string()))
    videos = videos.append_column("split_unseen", pa.array(split_unseen, pa.string()))
    schemas.check_schema(videos, schemas.VIDEOS, "videos manifest")
    pq.write_table(videos, tmp / VIDEOS_FILE)
    digest.update(json.dumps(videos.to_pylist(), sort_keys=True).encode())

    fresh = side_sizes(sides_dir)
    splits = {}
    for name, sides in (("random", split_random), ("unseen", split_unseen)):
        splits[name] = {
            side: {"videos": sides.count(side), "words": len({w for w, s in zip(words, sides) if s == side})}
            for side in ("train", "test")
        }
        if f"validation_{name}" in fresh:
            splits[name]["validation"] = fresh[f"validation_{name}"] | {
                "how": "fresh scenes (their own seeds) of the test side's words: where choices are made"}
    shutil.rmtree(out_dir, ignore_errors=True)
    os.replace(tmp, out_dir)
    return {
        "videos": videos.num_rows,
        "frames": n_frames,
        "keyframes": n_keyframes,
        "words": len(set(words)),
        "rejected_episodes": index["rejected_episodes"],
        "image_size": index["image_size"],
        "splits": splits,
        **({"fresh_sides": {k: v for k, v in fresh.items() if not k.startswith("validation_")}} if fresh else {}),
        "content_hash": digest.hexdigest(),
    }


def write_side_manifest(raw_dir: Path, out_dir: Path, label: str) -> None:
    """A fresh side's shards -> out_dir/{videos,frames}.parquet, `label` in both split columns (it is on
    no side of either split)."""
    _, pairs = _shard_paths(Path(raw_dir))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True)
    with pq.ParquetWriter(out_dir / FRAMES_FILE, schemas.FRAMES) as writer:
        for _, frames_path in pairs:
            writer.write_table(_read(frames_path, schemas.FRAMES))
    videos = pa.concat_tables([_read(videos_path, schemas.RAW_VIDEOS) for videos_path, _ in pairs])
    for column in ("split_random", "split_unseen"):
        videos = videos.append_column(column, pa.array([label] * videos.num_rows, pa.string()))
    pq.write_table(videos, out_dir / VIDEOS_FILE)


def _read_manifest(path: Path, schema: pa.Schema, filters=None, columns: list[str] | None = None) -> pa.Table:
    """A manifest (or the `columns` of it), its schema checked before a row is used: missing,
    truncated or of other columns is one line."""
    if not path.is_file():
        raise SeeppError(f"{path} is missing: run the manifest stage (dvc repro manifest)")
    fix = "rerun the manifest stage (dvc repro manifest)"
    try:
        found = pq.read_schema(path)
    except (pa.ArrowException, OSError):
        raise SeeppError(f"{path} is not a readable Parquet file: {fix}") from None
    wanted = pa.schema([schema.field(name) for name in columns]) if columns else schema
    have = {field.name: field for field in found}
    wrong = [field.name for field in wanted if field.name not in have or not have[field.name].type.equals(field.type)]
    if wrong or (columns is None and found.names != schema.names):
        raise SeeppError(f"{path} does not have the manifest's columns" +
                         (f" (missing or of another type: {', '.join(wrong)})" if wrong else "") + f": {fix}")
    try:
        return pq.read_table(path, filters=filters, columns=columns)
    except (pa.ArrowException, OSError):
        raise SeeppError(f"{path} is damaged: {fix}") from None


def read_videos(manifest_dir: Path, columns: list[str] | None = None) -> pa.Table:
    """The videos manifest, or the `columns` of it."""
    return _read_manifest(Path(manifest_dir) / VIDEOS_FILE, schemas.VIDEOS, columns=columns)


def video_objects(video: dict) -> list[Obj]:
    """A videos row's objects column as grammar objects (the scene's 6 color-letter pairs)."""
    return [Obj(o["color"], o["letter"]) for o in video["objects"]]


def read_frames(manifest_dir: Path, video_id: str | None = None) -> pa.Table:
    """Frames, all or one video's, in frame order."""
    filters = [("video_id", "=", video_id)] if video_id is not None else None
    return _read_manifest(Path(manifest_dir) / FRAMES_FILE, schemas.FRAMES, filters)
