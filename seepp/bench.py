"""Benchmarks: speed and memory, measured, printed, never asserted."""

from __future__ import annotations

import resource
import time

from seepp.config import DataParams, RenderParams
from seepp.sim.render import plan_videos, render_video
from seepp.sim.world import World


def bench_render(params: dict, n_videos: int) -> list[dict]:
    """Videos/s and frames/s in one process, keyframe-only and dense, plus peak memory."""
    data, render = DataParams.from_params(params), RenderParams.from_params(params)
    jobs = plan_videos(data)[:n_videos]
    world = World(render.image_size)
    rows = []
    try:
        render_video(world, jobs[0], data, render)  # warm-up: glyph meshes, URDF parsing
        for mode in ("keyframe", "dense"):
            frames = 0
            start = time.perf_counter()
            for job in jobs:
                episode, _ = render_video(world, job, data, render, dense=mode == "dense")
                frames += len(episode.frames)
            seconds = time.perf_counter() - start
            rows.append({
                "mode": mode, "videos": len(jobs), "frames": frames, "seconds": round(seconds, 3),
                "videos_per_s": round(len(jobs) / seconds, 3), "frames_per_s": round(frames / seconds, 2),
                "image_size": render.image_size,
                "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
            })
    finally:
        world.close()
    return rows


def bench_ocr(model_dir, manifest_dir, n_frames: int) -> list[dict]:
    """Frames/s of reading (board and inventory) on this machine, one frame at a time and
    in batches of 64, on the manifests' first keyframes."""
    import pyarrow.compute as pc

    from seepp.data.frames import decode_frames
    from seepp.data.manifest import read_frames
    from seepp.ocr.model import OcrReader

    reader = OcrReader(model_dir)
    frames = read_frames(manifest_dir)
    keyframes = frames.filter(pc.is_valid(frames["keyframe_index"])).slice(0, n_frames)
    images = decode_frames(keyframes["image_png"].to_pylist())
    reader.read(images[:1])  # warm-up
    rows = []
    for batch in (1, 64):
        start = time.perf_counter()
        for i in range(0, len(images), batch):
            reader.read(images[i:i + batch])
        seconds = time.perf_counter() - start
        rows.append({"batch": batch, "frames": len(images), "seconds": round(seconds, 3),
                     "frames_per_s": round(len(images) / seconds, 1),
                     "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)})
    return rows
