"""The `render` stage: every video of the dataset, rendered in shards by worker processes.

Video i's scene comes from a generator seeded by (seed, i, attempt) alone, and each
shard is a fixed range of videos, so the output is byte-identical for any number of
workers. Everything is written into a temporary folder that replaces `out_dir` only
when every shard and the index are complete.
"""

from __future__ import annotations

import io
import json
import multiprocessing
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from PIL import Image

from seepp.core.errors import SeeppError, sigterm_raises_exit
from seepp.core.files import file_lock, file_sha256
from seepp.core.grammar import task_text
from seepp.core.params import DataParams, RenderParams
from seepp.core.policy import plan_actions, sample_order
from seepp.core.progress import progress_bar
from seepp.core.workers import default_workers, die_with_parent, pool_map, worker_pool
from seepp.data import schemas
from seepp.data.words import load_words
from seepp.sim.episode import Episode, EpisodeFailed, run_episode
from seepp.sim.scene import sample_scene
from seepp.sim.world import World

MAX_ATTEMPTS = 20  # episodes tried for one video before the stage gives up
_WORDS_SALT = 1  # keeps the word draw's stream apart from the scenes'


@dataclass(frozen=True)
class VideoJob:
    index: int
    word: str
    # The dataset's videos draw from (seed, index, attempt); a fresh side (seepp.data.sides) from
    # (seed, *stream, index, attempt), so its scenes are none of the dataset's.
    stream: tuple[int, ...] = ()
    prefix: str = "v"
    any_distractor: bool = False  # distractors from all 26 letters, whatever the word

    @property
    def video_id(self) -> str:
        return f"{self.prefix}{self.index:05d}"


def choose_words(words: list[str], data: DataParams, rng: np.random.Generator) -> list[str]:
    """n_words distinct words, of which a fixed share (the paper's 381 of 3368) holds an
    unseen letter, so the `unseen` split has the paper's proportions at any scale."""
    unseen = set(data.unseen_letters)
    # a word needs a distinct color for each repeat of a letter (BOOK: two colors of O)
    words = [w for w in words if max(w.count(ch) for ch in w) <= len(data.colors)]
    with_unseen = [w for w in words if unseen & set(w)]
    without = [w for w in words if not unseen & set(w)]
    n_unseen = max(1, round(data.n_words * data.unseen_word_fraction))
    n_seen = data.n_words - n_unseen
    if n_seen < 1:
        raise SeeppError(f"params: data.n_words={data.n_words} leaves no word for the unseen split's training side")
    if n_unseen > len(with_unseen) or n_seen > len(without):
        raise SeeppError(
            f"params: data.n_words={data.n_words} needs {n_unseen} words with an unseen letter and {n_seen} without; "
            f"{data.word_list} has {len(with_unseen)} and {len(without)}"
        )
    chosen = [with_unseen[i] for i in rng.choice(len(with_unseen), n_unseen, replace=False)]
    chosen += [without[i] for i in rng.choice(len(without), n_seen, replace=False)]
    return sorted(chosen)


def plan_videos(data: DataParams) -> list[VideoJob]:
    """Which word each video spells: every chosen word once, then the rest drawn at random
    within two groups, so that the words holding an unseen letter get their share of the
    videos exactly (the unseen split's test side: the paper's 499 of 5154)."""
    rng = np.random.default_rng([data.seed, _WORDS_SALT])
    chosen = choose_words(load_words(data.word_list), data, rng)
    unseen = set(data.unseen_letters)
    groups = [[w for w in chosen if unseen & set(w)], [w for w in chosen if not unseen & set(w)]]
    n_unseen = min(max(round(data.n_videos * data.unseen_video_fraction), len(groups[0])),
                   data.n_videos - len(groups[1]))
    words = []
    for group, n in zip(groups, (n_unseen, data.n_videos - n_unseen)):
        words += group + [group[i] for i in rng.integers(len(group), size=n - len(group))]
    return [VideoJob(i, words[j]) for i, j in enumerate(rng.permutation(len(words)))]


def render_video(world: World, job: VideoJob, data: DataParams, render: RenderParams,
                 dense: bool | None = None, sample=sample_scene) -> tuple[Episode, int]:
    """The episode for `job` and how many sampled episodes failed the final check first;
    every frame when `dense` (default: render.dense), else the 5 keyframes. `sample` draws the scene
    (seepp.sim.scene.sample_scene's arguments: the robustness suite's samplers turn the board)."""
    dense = render.dense if dense is None else dense
    for attempt in range(MAX_ATTEMPTS):
        rng = np.random.default_rng([data.seed, *job.stream, job.index, attempt])
        hidden = frozenset() if job.any_distractor else frozenset(data.unseen_letters)
        scene = sample(job.word, data.colors, hidden, rng)
        actions = plan_actions(scene.word_objects, sample_order(rng))
        try:
            return run_episode(world, scene, actions, render.frames_per_action, dense), attempt
        except EpisodeFailed:
            continue
    raise SeeppError(f"video {job.video_id} ({job.word}): {MAX_ATTEMPTS} episodes in a row failed the board check")


def png_bytes(image: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG", compress_level=6)
    return buffer.getvalue()


def _slot(obj):
    return {"letter": obj.letter, "color": obj.color} if obj else {"letter": None, "color": None}


def episode_rows(job: VideoJob, episode: Episode, rejected: int) -> tuple[dict, list[dict]]:
    scene = episode.scene
    video = {
        "video_id": job.video_id,
        "word": job.word,
        "task": task_text(job.word),
        "objects": [{"letter": p.obj.letter, "color": p.obj.color, "x": p.pose.x, "y": p.pose.y, "yaw": p.pose.yaw}
                    for p in scene.placements],
        "board_pose": {"x": scene.board.x, "y": scene.board.y, "yaw": scene.board.yaw},
        "plan": [a.text for a in episode.actions],
        "plan_csm": [vars(a.csm) for a in episode.actions],
        "n_frames": len(episode.frames),
        "rejected": rejected,
    }
    frames = [{
        "video_id": job.video_id,
        "frame_index": i,
        "keyframe_index": frame.keyframe_index,
        "action_index": frame.action_index,
        "action": None if frame.action_index is None else episode.actions[frame.action_index].text,
        "image_png": png_bytes(frame.image),
        "board": [_slot(obj) for obj in frame.board],
    } for i, frame in enumerate(episode.frames)]
    return video, frames


def shard_name(shard: int) -> str:
    return f"shard-{shard:05d}"


def render_shard(shard: int, jobs: list[VideoJob], data: DataParams, render: RenderParams, out_dir: Path) -> dict:
    world = World(render.image_size)
    videos, frames = [], []
    try:
        for job in jobs:
            episode, rejected = render_video(world, job, data, render)
            video, rows = episode_rows(job, episode, rejected)
            videos.append(video)
            frames.extend(rows)
    finally:
        world.close()
    files = {}
    for kind, rows, schema in (("videos", videos, schemas.RAW_VIDEOS), ("frames", frames, schemas.FRAMES)):
        path = out_dir / f"{shard_name(shard)}.{kind}.parquet"
        pq.write_table(pa.Table.from_pylist(rows, schema=schema), path)
        files[kind] = {"file": path.name, "sha256": file_sha256(path)}
    return {"shard": shard, "videos": len(videos), "frames": len(frames),
            "rejected": sum(v["rejected"] for v in videos), "files": files}


def _render_shards(shards: list[list[VideoJob]], data: DataParams, render: RenderParams, out_dir: Path,
                   workers: int, show_progress: bool) -> list[dict]:
    with progress_bar(f"render ({workers} workers)", total=sum(map(len, shards)), enabled=show_progress) as advance:
        if workers == 1:
            results = []
            for k, shard_jobs in enumerate(shards):
                results.append(render_shard(k, shard_jobs, data, render, out_dir))
                advance(len(shard_jobs))
            return results
        # spawn, not fork: each worker gets a clean pybullet, never a copy of ours
        context = multiprocessing.get_context("spawn")
        with worker_pool(workers, context, die_with_parent) as pool:
            return pool_map(pool, render_shard, [(k, s, data, render, out_dir) for k, s in enumerate(shards)],
                            lambda k: advance(len(shards[k])))


def _check_shards(folder: Path, index: dict) -> None:
    """Every shard the index lists is in `folder` with its checksum, and nothing else is."""
    listed = {entry["file"]: entry["sha256"] for shard in index["shards"] for entry in shard["files"].values()}
    present = {path.name for path in folder.iterdir()}
    if present != set(listed) or sum(r["videos"] for r in index["shards"]) != index["videos"]:
        raise SeeppError(f"render: the shards in {folder} differ from its index (missing: "
                         f"{sorted(set(listed) - present)}, unlisted: {sorted(present - set(listed))}); nothing replaced")
    for name, sha in listed.items():
        if file_sha256(folder / name) != sha:
            raise SeeppError(f"render: {folder / name} changed after it was written; nothing replaced")


def render_dataset(data: DataParams, render: RenderParams, out_dir: Path, workers: int | None = None,
                   show_progress: bool = True, jobs: list[VideoJob] | None = None) -> dict:
    """Render every video the params plan (or only `jobs`) into `out_dir`."""
    jobs = plan_videos(data) if jobs is None else jobs
    shards = [jobs[i:i + render.videos_per_shard] for i in range(0, len(jobs), render.videos_per_shard)]
    workers = max(1, min(workers or default_workers(), len(shards)))
    out_dir = Path(out_dir)
    # One render per output folder at a time; each writes its own temp folder, renamed over the
    # output only once its index matches the shards on disk.
    with sigterm_raises_exit(), file_lock(out_dir.with_name(f".{out_dir.name}.lock"),
                                            f"another render is writing {out_dir}: wait for it to finish"):
        for stale in out_dir.parent.glob(f".{out_dir.name}.*.partial"):  # left by a render that was killed
            shutil.rmtree(stale, ignore_errors=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".partial", dir=out_dir.parent))
        try:
            results = _render_shards(shards, data, render, tmp, workers, show_progress)
            index = {
                "videos": len(jobs),
                "frames": sum(r["frames"] for r in results),
                "words": len({job.word for job in jobs}),
                "rejected_episodes": sum(r["rejected"] for r in results),
                "image_size": render.image_size,
                "dense": render.dense,
                "unseen_letters": list(data.unseen_letters),
                "shards": results,
            }
            _check_shards(tmp, index)
            (tmp / schemas.INDEX_FILE).write_text(json.dumps(index, indent=1) + "\n")
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        tmp.chmod(0o755)  # mkdtemp's 0700 would keep the dataset from other users
        shutil.rmtree(out_dir, ignore_errors=True)
        os.replace(tmp, out_dir)
    return index


def first_frame(scene) -> np.ndarray:
    """A scene rendered before any action, as the models see it: [64, 64, 3] uint8."""
    from seepp.data.frames import to_model_frame

    world = World(64)
    try:
        world.build(scene.board, [(p.obj, p.pose) for p in scene.placements])
        image = world.render()
    finally:
        world.close()
    return to_model_frame(Image.fromarray(image))
