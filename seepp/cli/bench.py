"""`seepp bench ...`: speed and memory, measured (never asserted in tests)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from seepp.cli.app import ParamsOption, at_least, bench_app, example, print_table
from seepp.core.errors import SeeppError
from seepp.core.params import load_params
from seepp.core.paths import MANIFEST_DIR, OCR_DIR, PLANNER_DIR, TEXT_ENCODER_DIR, VIDEO_DIR


@bench_app.command("plan", short_help="Plans/s on this machine's CPU.",
                   epilog=example("seepp bench plan --plans 50"))
def bench_plan_command(model: Path = typer.Option(PLANNER_DIR, help="planner folder"),
                       plans: int = typer.Option(20, help="plans per measurement"),
                       as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Plans/s on this machine's CPU: greedy one at a time (free and grammar-constrained),
    and 8 constrained plans sampled at once."""
    from seepp.experiments.bench import bench_plan

    if plans < 1:
        raise SeeppError("--plans must be at least 1")
    headers = {"mode": "mode", "plans": "plans", "seconds": "s", "plans_per_s": "plans/s"}
    _print_rows("seepp bench plan (CPU)", bench_plan(model, plans, show_progress=not as_json), headers, as_json)


@bench_app.command("render", short_help="Videos/s, frames/s and peak memory of rendering.",
                   epilog=example("seepp bench render --videos 10 --workers 2"))
def bench_render_command(params: Path = ParamsOption, videos: int = typer.Option(20, help="videos per mode"),
                         workers: int = typer.Option(None, help="render stage processes (default: $SEEPP_WORKERS "
                                                                "or one per core)"),
                         as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Videos/s, frames/s and peak memory of rendering, keyframe-only and dense, each beside the
    renderer's own limit (the same frames rendered with nothing else); then the render stage on
    `--workers` processes, keyframe-only."""
    from seepp.core.workers import default_workers
    from seepp.experiments.bench import bench_render

    at_least(videos, 1, "--videos")
    if workers is not None:
        at_least(workers, 1, "--workers")
    headers = {"mode": "mode", "videos": "videos", "frames": "frames", "seconds": "s", "videos_per_s": "videos/s",
               "frames_per_s": "frames/s", "limit_videos_per_s": "limit videos/s", "of_limit_percent": "% of limit",
               "image_size": "px", "peak_rss_mib": "peak MiB"}
    rows = bench_render(load_params(params), videos, workers or default_workers())
    _print_rows("seepp bench render", rows, headers, as_json)


@bench_app.command("ocr", short_help="Frames/s and peak memory of the OCR.",
                   epilog=example("seepp bench ocr --frames 512 --json"))
def bench_ocr_command(model: Path = typer.Option(OCR_DIR, help="OCR folder"),
                      manifests: Path = typer.Option(MANIFEST_DIR, help="manifest folder (frames to read)"),
                      frames: int = typer.Option(256, help="keyframes to read"),
                      as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Frames/s and peak memory of the OCR reading frames on the CPU, one at a time and in batches."""
    from seepp.experiments.bench import bench_ocr

    if frames < 1:
        raise SeeppError("--frames must be at least 1")
    headers = {"batch": "batch", "frames": "frames", "seconds": "s", "frames_per_s": "frames/s",
               "peak_rss_mib": "peak MiB"}
    _print_rows("seepp bench ocr (CPU)", bench_ocr(model, manifests, frames), headers, as_json)


@bench_app.command("train", short_help="Training frames/s of each video model.",
                   epilog=example("seepp bench train --steps 10"))
def bench_train_command(params: Path = ParamsOption,
                        manifests: Path = typer.Option(MANIFEST_DIR, help="manifest folder"),
                        steps: int = typer.Option(5, help="training steps per model (after one warm-up step)"),
                        encoder: Path = typer.Option(TEXT_ENCODER_DIR, help="text encoder folder (for ECSM)"),
                        as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Training frames/s of each video model (forward + backward + Adam) at the params' sizes, and peak memory."""
    from seepp.experiments.bench import bench_train

    if steps < 1:
        raise SeeppError("--steps must be at least 1")
    headers = {"model": "model", "parameters": "parameters", "batch": "batch", "frames": "frames", "seconds": "s",
               "frames_per_s": "frames/s", "peak_mib": "peak MiB"}
    _print_rows(f"seepp bench train ({_device_name()})", bench_train(load_params(params), manifests, steps, encoder),
                headers, as_json)


@bench_app.command("imagine", epilog=example("seepp bench imagine --repeats 3"))
def bench_imagine_command(model: Path = typer.Option(VIDEO_DIR, help="video model folder"),
                          manifests: Path = typer.Option(MANIFEST_DIR, help="manifest folder"),
                          repeats: int = typer.Option(5, help="timed runs per row"),
                          as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Seconds to imagine a 4-step plan, 1 and 8 samples at once."""
    from seepp.experiments.bench import bench_imagine

    if repeats < 1:
        raise SeeppError("--repeats must be at least 1")
    headers = {"model": "model", "samples": "samples", "frames": "frames", "seconds": "s", "peak_mib": "peak MiB"}
    _print_rows(f"seepp bench imagine ({_device_name()})", bench_imagine(model, manifests, repeats), headers, as_json)


def _device_name() -> str:
    from seepp.nn.training import device

    return "GPU" if device().type == "cuda" else "CPU"


def _print_rows(title: str, rows: list[dict], headers: dict[str, str], as_json: bool):
    if as_json:
        typer.echo(json.dumps(rows, indent=2))
        return
    print_table(title, [headers[key] for key in rows[0]], [[str(v) for v in row.values()] for row in rows],
                right=tuple(headers[key] for key in rows[0] if key not in ("mode", "model")))
