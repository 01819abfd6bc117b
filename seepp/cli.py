"""`seepp`: one command with a subcommand per pipeline stage and for using the results."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from seepp.config import DATA_METRICS, MANIFEST_DIR, PARAMS_FILE, RAW_DIR, load_params
from seepp.errors import SeeppError, run_or_exit
from seepp.files import write_json

app = typer.Typer(help="See-PP: language-guided cognitive planning with video prediction.",
                  no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)
bench_app = typer.Typer(help="Measure speed and memory.", no_args_is_help=True)
app.add_typer(bench_app, name="bench")

ParamsOption = typer.Option(PARAMS_FILE, "--params", help="params file")


@app.command()
def render(params: Path = ParamsOption, out: Path = typer.Option(RAW_DIR, help="output folder"),
           workers: int = typer.Option(0, help="worker processes (0: one per CPU core, or $SEEPP_WORKERS)"),
           quiet: bool = typer.Option(False, help="no progress bar")):
    """Render the robot-spelling videos (sharded, in parallel)."""
    from seepp.sim.render import render_dataset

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
    from seepp.data.manifest import read_frames, read_videos
    from seepp.viz import frames_gif, keyframe_strip

    videos = read_videos(manifests)
    rows = [v for v in videos.to_pylist() if v["video_id"] == video_id]
    if not rows:
        raise SeeppError(f"no video {video_id!r} in {manifests} (ids run {videos['video_id'][0]}.."
                         f"{videos['video_id'][-1]})")
    frames = read_frames(manifests, video_id)
    out = out or Path(f"{video_id}.png")
    gif = gif or out.with_suffix(".gif")
    keyframe_strip(rows[0], frames, tile).save(out)
    frames_gif(frames, gif, tile)
    typer.echo(f"{out} ({rows[0]['task']}), {gif} ({frames.num_rows} frames)")


@bench_app.command("render")
def bench_render_command(params: Path = ParamsOption, videos: int = typer.Option(4, help="videos per mode"),
                         as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Videos/s, frames/s and peak memory of rendering, keyframe-only and dense."""
    from seepp.bench import bench_render

    if videos < 1:
        raise SeeppError("--videos must be at least 1")
    rows = bench_render(load_params(params), videos)
    if as_json:
        typer.echo(json.dumps(rows, indent=2))
        return
    headers = {"mode": "mode", "videos": "videos", "frames": "frames", "seconds": "s", "videos_per_s": "videos/s",
               "frames_per_s": "frames/s", "image_size": "px", "peak_rss_mib": "peak MiB"}
    table = Table(title="seepp bench render (one process)")
    for key in rows[0]:
        table.add_column(headers[key], justify="left" if key == "mode" else "right")
    for row in rows:
        table.add_row(*(str(v) for v in row.values()))
    Console().print(table)


@app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
def repro(ctx: typer.Context, profile: str = typer.Option(None, help="a profile in profiles/ (e.g. ci, paper)")):
    """Run the DVC pipeline: `dvc repro`, or `dvc exp run -S ...` with a profile's overrides."""
    from seepp import profiles

    command = ["dvc", "exp", "run", *profiles.set_arguments(profile)] if profile else ["dvc", "repro"]
    command += ctx.args
    typer.echo("$ " + " ".join(command), err=True)
    code = subprocess.call(command)
    if code:
        raise SeeppError(f"{command[0]} {command[1]} failed (exit {code})")


def main():
    run_or_exit(app)


if __name__ == "__main__":
    main()
