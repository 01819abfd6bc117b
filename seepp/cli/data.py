"""`seepp render`, `manifest`, `show`: the dataset."""

from __future__ import annotations

from pathlib import Path

import typer

from seepp.cli.app import OUTPUTS, ParamsOption, app, at_least, example, found, video_id_of, video_row, writable_file
from seepp.core.files import write_json
from seepp.core.params import load_params
from seepp.core.paths import DATA_METRICS, MANIFEST_DIR, RAW_DIR


@app.command(epilog=example("seepp render --out outputs/raw --workers 2"))
def render(params: Path = ParamsOption, out: Path = typer.Option(RAW_DIR, help="output folder"),
           workers: int = typer.Option(0, help="worker processes (0: one per CPU core, or $SEEPP_WORKERS)"),
           quiet: bool = typer.Option(False, help="no progress bar")):
    """Render the robot-spelling videos (sharded, in parallel)."""
    at_least(workers, 0, "--workers")
    from seepp.data.render import render_dataset

    checked = load_params(params)
    index = render_dataset(checked.data, checked.render, out, workers or None, show_progress=not quiet)
    typer.echo(f"{index['videos']} videos, {index['frames']} frames, {index['rejected_episodes']} "
               f"rejected episodes -> {out}")


@app.command(epilog=example("seepp manifest --raw outputs/raw --out outputs/manifests \\",
                            "  --metrics outputs/data.json"))
def manifest(params: Path = ParamsOption, raw: Path = typer.Option(RAW_DIR, help="render's output"),
             out: Path = typer.Option(MANIFEST_DIR, help="manifest folder"),
             metrics: Path = typer.Option(DATA_METRICS, help="metrics file")):
    """Build the Parquet manifests and the random/unseen splits."""
    from seepp.data.manifest import build_manifest

    result = build_manifest(load_params(params).data, raw, out)
    write_json(metrics, result)
    typer.echo(f"{result['videos']} videos, {result['frames']} frames, {result['words']} words -> {out}")


@app.command(short_help="One video's keyframes beside its plan, and a GIF of it.",
             epilog=example('seepp show v00007 --out outputs/v00007.png', 'seepp show v00007 --keyframe 2'))
def show(video_id: str, out: Path = typer.Option(None, help="keyframe strip PNG (default outputs/VIDEO_ID.png)"),
         gif: Path = typer.Option(None, help="GIF of all frames (default: --out with .gif)"),
         keyframe: int = typer.Option(None, help="instead, write keyframe K (0: the initial frame) alone, as stored, "
                                      "to --out: what `seepp read` and `seepp plan --image` take"),
         manifests: Path = typer.Option(MANIFEST_DIR, help="manifest folder"),
         tile: int = typer.Option(192, help="pixels per frame in the outputs")):
    """Keyframes of one video side by side with its plan, and a GIF of its frames (or one keyframe's PNG)."""
    from seepp.core.grammar import N_KEYFRAMES

    video_id = video_id_of(video_id)
    at_least(tile, 16, "--tile", 1024)
    if keyframe is not None:
        at_least(keyframe, 0, "--keyframe", N_KEYFRAMES - 1)
    default = OUTPUTS / (f"{video_id}.png" if keyframe is None else f"{video_id}_keyframe{keyframe}.png")
    out = writable_file(out or default, "--out", ".png")
    if keyframe is None:
        gif = writable_file(gif or out.with_suffix(".gif"), "--gif", ".gif")
    from seepp.core.files import atomic_path
    from seepp.data.manifest import read_frames
    from seepp.data.viz import frames_gif, keyframe_strip

    video = video_row(video_id, found(manifests, "--manifests"))
    frames = read_frames(manifests, video_id)
    if keyframe is not None:
        [png] = [row["image_png"] for row in frames.to_pylist() if row["keyframe_index"] == keyframe]
        with atomic_path(out) as tmp:
            tmp.write_bytes(png)
        typer.echo(f"{out} (keyframe {keyframe} of {video_id}: {video['task']})")
        return
    keyframe_strip(video, frames, tile).save(out)
    frames_gif(frames, gif, tile, task=video["task"])
    typer.echo(f"{out} ({video['task']}), {gif} ({frames.num_rows} frames)")
