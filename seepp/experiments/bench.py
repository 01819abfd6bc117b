"""Benchmarks: speed and memory, measured, printed, never asserted."""

from __future__ import annotations

import resource
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from seepp.core.params import Params
from seepp.data.render import plan_videos, render_dataset, render_video
from seepp.sim.world import World


def _peak_mib() -> float:
    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)


def bench_render(params: Params, n_videos: int, workers: int) -> list[dict]:
    """Videos/s and frames/s, keyframe-only and dense, in one process, each beside the limit
    the renderer sets: the same frames of the same scenes rendered with nothing else (no
    sampling, no IK, no board check). Then the render stage itself (PNG and Parquet
    included) on `workers` processes, the same videos keyframe-only."""
    data, render = params.data, params.render
    jobs = plan_videos(data)[:n_videos]
    world = World(render.image_size)
    rows = []
    try:
        render_video(world, jobs[0], data, render)  # warm-up: glyph meshes, URDF parsing
        for mode in ("keyframe", "dense"):
            start = time.perf_counter()
            episodes = [render_video(world, job, data, render, dense=mode == "dense")[0] for job in jobs]
            seconds = time.perf_counter() - start
            frames = sum(len(e.frames) for e in episodes)
            rendering = 0.0
            for episode in episodes:
                world.build(episode.scene.board, [(p.obj, p.pose) for p in episode.scene.placements])
                start = time.perf_counter()
                for _ in episode.frames:
                    world.render()
                rendering += time.perf_counter() - start
            rows.append(_render_row(mode, len(jobs), frames, seconds, render.image_size, limit=len(jobs) / rendering))
    finally:
        world.close()
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        # shards small enough that every worker gets two
        keyframes_only = replace(render, dense=False, videos_per_shard=max(1, n_videos // (2 * workers)))
        index = render_dataset(data, keyframes_only, Path(tmp) / "raw", workers=workers, show_progress=False,
                               jobs=jobs)
        rows.append(_render_row(f"stage, {workers} workers", n_videos, index["frames"], time.perf_counter() - start,
                                render.image_size, limit=None))
    return rows


def _render_row(mode: str, videos: int, frames: int, seconds: float, image_size: int, limit: float | None) -> dict:
    return {
        "mode": mode, "videos": videos, "frames": frames, "seconds": round(seconds, 3),
        "videos_per_s": round(videos / seconds, 3), "frames_per_s": round(frames / seconds, 2),
        "limit_videos_per_s": None if limit is None else round(limit, 3),
        "of_limit_percent": None if limit is None else round(100 * videos / seconds / limit, 1),
        "image_size": image_size, "peak_rss_mib": _peak_mib(),
    }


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
                     "peak_rss_mib": _peak_mib()})
    return rows


def bench_train(params: Params, manifest_dir, steps: int, encoder_dir) -> list[dict]:
    """Training frames/s (forward + backward + Adam step) of each model at the params' sizes,
    on real keyframe batches; peak memory of the process so far (GPU: of the step)."""
    import torch

    from seepp.core.errors import SeeppError
    from seepp.core.registry import MODELS
    from seepp.data.manifest import read_frames, read_videos
    from seepp.data.splits import train_test
    from seepp.nn.training import adamw, device
    from seepp.text.encoders import read_spec
    from seepp.video.conditioning import Conditioner
    from seepp.video.data import read_sequences, to_float
    from seepp.video.model import build_model, parameter_count
    from seepp.video.inputs import CopySupervision, StepVectors, model_config

    train, _ = train_test(read_videos(manifest_dir).to_pylist(), "random")
    base = replace(params.video, model="svg_lp")
    data = read_sequences(read_frames(manifest_dir), train[:base.batch_size], base.mode)
    where = device()
    rows = []
    for kind in MODELS:
        try:
            spec = read_spec(encoder_dir) if MODELS[kind][0] == "text_encoder" else None
            conditioner = Conditioner.build(kind, train, spec)
        except SeeppError as error:  # no text encoder yet: the other models still measure
            rows.append({"model": kind, "parameters": f"n/a: {error}"[:60], "batch": "", "frames": "",
                         "seconds": "", "frames_per_s": "", "peak_mib": ""})
            continue
        video = replace(params.video, model=kind)
        model = build_model(model_config(video, conditioner)).to(where).train()
        optimizer = adamw(model.parameters(), video.learning_rate, betas=(video.beta1, 0.999))
        videos = torch.arange(len(data))
        frames = to_float(data.frames[videos]).to(where)
        extra = {}
        if kind == "ecsm_copy":  # the step as training takes it: letters pasted, the simulator's geometry
            frames, extra = CopySupervision(video, data, conditioner)(frames, videos, 0)
        vectors = StepVectors(conditioner, data)(videos)
        vectors = None if vectors is None else vectors.to(where)
        if where.type == "cuda":
            torch.cuda.reset_peak_memory_stats()
        for step in range(steps + 1):
            if step == 1:  # the first step warms up
                start = time.perf_counter()
            out = model(frames, vectors, **extra)
            optimizer.zero_grad()
            out["loss"].backward()
            optimizer.step()
        if where.type == "cuda":
            torch.cuda.synchronize()
        seconds = time.perf_counter() - start
        n_frames = steps * len(data) * (data.frames.shape[1] - 1)
        rows.append({"model": kind, "parameters": parameter_count(model), "batch": len(data), "frames": n_frames,
                     "seconds": round(seconds, 3), "frames_per_s": round(n_frames / seconds, 1),
                     "peak_mib": round(torch.cuda.max_memory_allocated() / 2**20, 1) if where.type == "cuda"
                     else _peak_mib()})
    return rows


def bench_imagine(model_dir, manifest_dir, repeats: int) -> list[dict]:
    """Seconds to imagine a 4-step plan from a test video's first frame, 1 and 8 samples."""
    from seepp.core.grammar import parse_action
    from seepp.data.manifest import read_frames, read_videos
    from seepp.data.splits import train_test
    from seepp.video.data import read_sequences
    from seepp.video.imagine import VideoPredictor, imagine

    predictor = VideoPredictor(model_dir)
    _, test = train_test(read_videos(manifest_dir).to_pylist(), "random")
    video = test[0]
    first = read_sequences(read_frames(manifest_dir, video["video_id"]), [video], "keyframe").frames[0, 0]
    first = first.permute(1, 2, 0).numpy()
    plan = [parse_action(text) for text in video["plan"]]
    imagine(predictor, first, video["task"], plan, 1)  # warm-up
    rows = []
    for samples in (1, 8):
        start = time.perf_counter()
        for i in range(repeats):
            frames = imagine(predictor, first, video["task"], plan, samples, seed=i)
        seconds = (time.perf_counter() - start) / repeats
        rows.append({"model": predictor.kind, "samples": samples, "frames": frames.shape[1] - 1,
                     "seconds": round(seconds, 4), "peak_mib": _peak_mib()})
    return rows


def bench_plan(model_dir, plans: int, show_progress: bool = True) -> list[dict]:
    """Plans/s of the planner in `model_dir` on "Spell the word MATE": greedy, free and constrained, one plan
    a call; and 8 constrained plans sampled a call."""
    from seepp.core.grammar import COLORS, Obj
    from seepp.core.progress import progress_bar
    from seepp.planner.decoding import Planner

    planner = Planner(model_dir)
    scene = [Obj(COLORS[i], ch) for i, ch in enumerate("MATEQZ")]
    modes = (("greedy, free", 1, False), ("greedy, constrained", 1, True), ("sampled x8, constrained", 8, True))
    rows = []
    with progress_bar("bench plan", total=sum(max(1, plans // batch) for _, batch, _ in modes),
                      enabled=show_progress) as advance:
        for mode, batch, constrained in modes:
            start, calls = time.perf_counter(), max(1, plans // batch)
            for i in range(calls):
                planner.plan("MATE", scene, batch, seed=i, constrained=constrained)
                advance()
            seconds = time.perf_counter() - start
            rows.append({"mode": mode, "plans": calls * batch, "seconds": round(seconds, 2),
                         "plans_per_s": round(calls * batch / seconds, 1)})
    return rows
