"""`seepp render`, `manifest`, `show`: the dataset."""

from __future__ import annotations

from pathlib import Path

import typer

from seepp.cli.app import ParamsOption, app, at_least, found, video_row, writable_file
from seepp.core.files import write_json
from seepp.core.params import load_params
from seepp.core.paths import DATA_METRICS, MANIFEST_DIR, RAW_DIR


@app.command()
def render(params: Path = ParamsOption, out: Path = typer.Option(RAW_DIR, help="output folder"),
           workers: int = typer.Option(0, help="worker processes (0: one per CPU core, or $SEEPP_WORKERS)"),
           quiet: bool = typer.Option(False, help="no progress bar")):
    """Render the robot-spelling videos (sharded, in parallel)."""
    at_least(workers, 0, "--workers")
    from seepp.data.render import render_dataset

    index = render_dataset(load_params(params), out, workers or None, show_progress=not quiet)
    typer.echo(f"{index['videos']} videos, {index['frames']} frames, {index['rejected_episodes']} "
               f"rejected episodes -> {out}")


@app.command()
def manifest(params: Path = ParamsOption, raw: Path = typer.Option(RAW_DIR, help="render's output"),
             out: Path = typer.Option(MANIFEST_DIR, help="manifest folder"),
             metrics: Path = typer.Option(DATA_METRICS, help="metrics file")):
    """Build the Parquet manifests and the random/unseen splits."""
    from seepp.data.manifest import build_manifest

    result = build_manifest(load_params(params), raw, out)
    write_json(metrics, result)
    typer.echo(f"{result['videos']} videos, {result['frames']} frames, {result['words']} words -> {out}")


@app.command()
def show(video_id: str, out: Path = typer.Option(None, help="keyframe strip PNG (default VIDEO_ID.png)"),
         gif: Path = typer.Option(None, help="GIF of all frames (default: --out with .gif)"),
         manifests: Path = typer.Option(MANIFEST_DIR, help="manifest folder"),
         tile: int = typer.Option(192, help="pixels per frame in the outputs")):
    """Keyframes of one video side by side with its plan, and a GIF of its frames."""
    at_least(tile, 16, "--tile", 1024)
    out = writable_file(out or Path(f"{video_id}.png"), "--out", ".png")
    gif = writable_file(gif or out.with_suffix(".gif"), "--gif", ".gif")
    from seepp.data.manifest import read_frames
    from seepp.data.viz import frames_gif, keyframe_strip

    video = video_row(video_id, found(manifests, "--manifests"))
    frames = read_frames(manifests, video_id)
    keyframe_strip(video, frames, tile).save(out)
    frames_gif(frames, gif, tile)
    typer.echo(f"{out} ({video['task']}), {gif} ({frames.num_rows} frames)")
