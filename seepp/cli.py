"""`seepp`: one command with a subcommand per pipeline stage and for using the results."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from seepp.baseline import BASELINE, FLOORS
from seepp.config import DATA_METRICS, MANIFEST_DIR, PARAMS_FILE, RAW_DIR, SPLITS, load_params
from seepp.errors import SeeppError, run_or_exit
from seepp.files import write_json
from seepp.language import TEXT_ENCODER_DIR
from seepp.ocr import OCR_DIR
from seepp.video import MODELS, VIDEO_DIR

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
    from seepp.data.manifest import read_frames
    from seepp.viz import frames_gif, keyframe_strip

    video = _video(video_id, manifests)
    frames = read_frames(manifests, video_id)
    out = out or Path(f"{video_id}.png")
    gif = gif or out.with_suffix(".gif")
    keyframe_strip(video, frames, tile).save(out)
    frames_gif(frames, gif, tile)
    typer.echo(f"{out} ({video['task']}), {gif} ({frames.num_rows} frames)")


def _video(video_id: str, manifests: Path) -> dict:
    """One video's manifest row; one clear line when there is no such video."""
    from seepp.data.manifest import read_videos

    videos = read_videos(manifests)
    rows = [v for v in videos.to_pylist() if v["video_id"] == video_id]
    if not rows:
        raise SeeppError(f"no video {video_id!r} in {manifests} (ids run {videos['video_id'][0]}.."
                         f"{videos['video_id'][-1]})")
    return rows[0]


@app.command()
def plan(task: str = typer.Argument(..., help='e.g. "Spell the word MATE"'),
         num_plans: int = typer.Option(1, "--num-plans", help="sample N plans (1: the greedy plan)"),
         scene: str = typer.Option(None, help="VIDEO_ID whose scene the scene-aware planner sees"),
         image: Path = typer.Option(None, help="or a frame (PNG) whose objects the OCR's inventory reader lists "
                                    "for the scene-aware planner"),
         ocr: Path = typer.Option(OCR_DIR, help="OCR folder (for --image)"),
         as_json: bool = typer.Option(False, "--json", help="print JSON"),
         model: Path = typer.Option(Path("models/planner"), help="planner folder"),
         manifests: Path = typer.Option(MANIFEST_DIR, help="manifest folder (for --scene)"),
         seed: int = typer.Option(0, help="sampling seed"),
         free: bool = typer.Option(False, "--free", help="the language model alone, without grammar-constrained "
                                   "decoding (which only lets it write valid plans)")):
    """Plan a task: the 4 instructions, one a line, in the grammar's exact templates."""
    from seepp.language.grammar import parse_task
    from seepp.language.plan_eval import is_valid
    from seepp.data.manifest import video_objects
    from seepp.language.planner import Planner

    word = parse_task(task)
    if num_plans < 1:
        raise SeeppError("--num-plans must be at least 1")
    if scene and image:
        raise SeeppError("give --scene or --image, not both")
    objects, where = None, None
    if scene:
        objects, where = video_objects(_video(scene, manifests)), f"the scene of {scene}"
    elif image:
        objects, where = list(_read_frame(image, ocr).inventory), f"the scene in {image} (as the OCR reads it)"
    missing = [ch for ch in sorted(set(word)) if objects is not None and word.count(ch) > sum(o.letter == ch for o in objects)]
    if missing:
        raise SeeppError(f"{where} lacks {', '.join(missing)}: {word} cannot be spelled there")
    plans = Planner(model).plan(word, objects, num_plans, seed, constrained=not free)
    result = {"task": task.strip(), "plans": [{
        "steps": [{"text": a.text, "color": a.obj.color, "letter": a.obj.letter, "relation": a.csm.relation,
                   "reference": a.csm.reference} for a in actions or []],
        "valid": actions is not None and is_valid(word, actions),
    } for actions in plans]}
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    for k, entry in enumerate(result["plans"]):
        if num_plans > 1:
            typer.echo(("\n" if k else "") + f"# plan {k + 1}: {'valid' if entry['valid'] else 'invalid'}")
        typer.echo("\n".join(step["text"] for step in entry["steps"]) or "(the planner's output does not parse)")


@app.command()
def imagine(task: str = typer.Argument(..., help='e.g. "Spell the word MATE"'),
            scene: str = typer.Option(None, help="VIDEO_ID: start from that dataset video's first frame "
                                      "(its ground truth goes beside the imagined frames)"),
            seed: int = typer.Option(None, help="or render a fresh scene for the word from this seed"),
            out: Path = typer.Option(Path("imagined.gif"), help="GIF to write"),
            frames: Path = typer.Option(None, help="also write every imagined frame as PNG into this folder"),
            samples: int = typer.Option(1, help="samples of z to imagine"),
            sample_seed: int = typer.Option(0, help="seed of the z samples"),
            model: Path = typer.Option(VIDEO_DIR, help="video model folder"),
            planner: Path = typer.Option(Path("models/planner"), help="planner folder"),
            manifests: Path = typer.Option(MANIFEST_DIR, help="manifest folder (for --scene)"),
            tile: int = typer.Option(128, help="pixels per frame in the GIF")):
    """Plan a task with the trained planner, then imagine it with the trained video model."""
    from PIL import Image

    from seepp.language.grammar import parse_task
    from seepp.language.planner import Planner
    from seepp.video.imagine import VideoPredictor
    from seepp.video.imagine import imagine as imagine_frames
    from seepp.viz import side_by_side_gif

    word = parse_task(task)
    if (scene is None) == (seed is None):
        raise SeeppError("give --scene VIDEO_ID or --seed N (a freshly rendered scene)")
    if samples < 1:
        raise SeeppError("--samples must be at least 1")
    if out.suffix.lower() != ".gif":
        raise SeeppError(f"--out {out}: the output is a GIF (name it .gif)")
    predictor = VideoPredictor(model)
    truth = None
    if scene is not None:
        video = _video(scene, manifests)
        truth, objects = _scene_frames(video, manifests, predictor.mode)
        first = truth[0]
        if parse_task(video["task"]) != word:
            truth = None  # another word than the video's: no ground truth to show
    else:
        first, objects = _fresh_scene(word, seed)
    plan = None
    if predictor.needs_plan:
        missing = [ch for ch in sorted(set(word)) if word.count(ch) > sum(o.letter == ch for o in objects)]
        if missing:
            raise SeeppError(f"the scene lacks {', '.join(missing)}: {word} cannot be spelled there")
        (plan,) = Planner(planner).plan(word, objects)
        if plan is None:
            raise SeeppError("the planner's output does not parse as a plan")
        typer.echo("\n".join(action.text for action in plan))
    else:
        typer.echo(f"({predictor.kind} imagines without a plan)")
    imagined = imagine_frames(predictor, first, task.strip(), plan, samples, sample_seed)
    videos = ([truth] if truth is not None and len(truth) == imagined.shape[1] else []) + list(imagined)
    labels = (["truth"] if len(videos) > samples else []) + [f"{predictor.kind} {k + 1}" for k in range(samples)]
    out.parent.mkdir(parents=True, exist_ok=True)
    side_by_side_gif(videos, labels, out, tile)
    if frames is not None:
        frames.mkdir(parents=True, exist_ok=True)
        for k, video in enumerate(imagined):
            for t, frame in enumerate(video):
                Image.fromarray(frame).save(frames / f"sample{k + 1}_{t:02d}.png")
    typer.echo(f"{out} ({imagined.shape[1]} frames, {samples} sample{'s' * (samples > 1)}"
               f"{', ground truth beside' if len(videos) > samples else ''})"
               + (f"; PNGs in {frames}" if frames is not None else ""))


def _scene_frames(video: dict, manifests: Path, mode: str):
    """A dataset video's frames in the model's mode ([T, 64, 64, 3] uint8) and its objects."""
    from seepp.data.manifest import read_frames, video_objects
    from seepp.video.data import read_sequences

    sequence = read_sequences(read_frames(manifests, video["video_id"]), [video], mode)
    return sequence.frames[0].permute(0, 2, 3, 1).numpy(), video_objects(video)


def _fresh_scene(word: str, seed: int):
    """A new scene for `word` (the dataset's scene sampler), rendered: its first frame and objects."""
    import numpy as np
    from PIL import Image

    from seepp.data.frames import to_model_frame
    from seepp.language.grammar import COLORS
    from seepp.sim.scene import sample_scene
    from seepp.sim.world import World

    sampled = sample_scene(word, COLORS, frozenset(), np.random.default_rng(seed))
    world = World(64)
    try:
        world.build(sampled.board, [(p.obj, p.pose) for p in sampled.placements])
        image = world.render()
    finally:
        world.close()
    return to_model_frame(Image.fromarray(image)), [p.obj for p in sampled.placements]


@app.command()
def report(out: Path = typer.Option(Path("metrics/tables.md"), help="markdown file to write"),
           figures: Path = typer.Option(Path("reports"), help="folder for the figures")):
    """The paper's tables with every evaluated run (workspace, DVC experiments, saved ablation runs) beside the
    paper's rows, its Figs. 3, 4 and 5, and reports/gallery.html."""
    from seepp.evaluate.report import write_report

    runs = write_report(Path.cwd(), out, figures)
    typer.echo(f"{out}: {len(runs)} evaluated run(s)" + ("" if runs else " (run `dvc repro evaluate` first)"))


def _read_frame(image: Path, model: Path):
    from seepp.data.frames import read_image_file
    from seepp.ocr.model import OcrReader

    frame = read_image_file(image)
    return OcrReader(model).read(frame[None])[0]


@app.command()
def read(image: Path = typer.Argument(..., help="a frame: PNG (or any image PIL reads), square; resized to "
                                      "64x64 by area averaging if it is another size"),
         model: Path = typer.Option(OCR_DIR, help="OCR folder"),
         as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Read a frame with the OCR: the board's 4 slots (letter and color) and the scene's inventory."""
    from seepp.language.grammar import SLOTS

    reading = _read_frame(image, model)
    if as_json:
        typer.echo(json.dumps({"image": str(image), **reading.to_json()}, indent=2))
        return
    table = Table(title=f"board in {image}: {reading.word}")
    for column in ("slot", "letter", "color", "confidence"):
        table.add_column(column, justify="right" if column == "confidence" else "left")
    for name, obj, confidence in zip(SLOTS, reading.board, reading.slot_confidence):
        table.add_row(name, obj.letter if obj else "(empty)", obj.color if obj else "", f"{confidence:.3f}")
    console = Console()
    console.print(table)
    console.print("inventory: " + (", ".join(o.text for o in reading.inventory) or "(nothing read)"))


@app.command()
def embed(text: str = typer.Argument(..., help='e.g. "the purple F"'),
          top: int = typer.Option(5, help="how many nearest concepts to print"),
          encoder_dir: Path = typer.Option(TEXT_ENCODER_DIR, "--encoder", help="text_encoder stage's folder"),
          params: Path = ParamsOption, manifests: Path = typer.Option(MANIFEST_DIR, help="manifests (one-hot only)"),
          as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Embed a text with the pipeline's text encoder and print the nearest of the 156 scene
    objects ("the purple F", ...) by cosine similarity."""
    import torch

    from seepp.language.encoders import load_encoder, read_spec, training_concepts
    from seepp.language.glyph_clip import scene_objects_texts

    if top < 1:
        raise SeeppError("--top must be at least 1")
    spec, concepts = read_spec(encoder_dir), None
    if spec["name"] == "onehot":
        from seepp.data.manifest import read_videos
        from seepp.data.splits import split_name, train_test

        train, _ = train_test(read_videos(manifests).to_pylist(), split_name(load_params(params)))
        concepts = training_concepts(train)
    encoder = load_encoder(spec, concepts)
    objects, texts = scene_objects_texts()
    if concepts is not None:  # CSM's dictionary holds concepts ("purple F"), not sentences
        texts = [o.concept for o in objects]
    vectors = encoder.encode([text, *texts])
    norms = vectors.norm(dim=1).clamp_min(1e-12)
    similarity = (vectors[1:] @ vectors[0]) / (norms[1:] * norms[0])
    best = torch.argsort(similarity, descending=True, stable=True)[:top].tolist()
    rows = [{"object": texts[i], "similarity": round(float(similarity[i]), 4)} for i in best]
    if as_json:
        typer.echo(json.dumps({"text": text, "encoder": encoder.identity, "nearest": rows}, indent=2))
        return
    table = Table(title=f"{text!r} with {encoder.identity}")
    table.add_column("nearest")
    table.add_column("cosine", justify="right")
    for row in rows:
        table.add_row(row["object"], f"{row['similarity']:.4f}")
    Console().print(table)


@bench_app.command("plan")
def bench_plan_command(model: Path = typer.Option(Path("models/planner"), help="planner folder"),
                       plans: int = typer.Option(20, help="plans per measurement")):
    """Plans/s on this machine's CPU: greedy one at a time (free and grammar-constrained),
    and 8 constrained plans sampled at once."""
    import time

    from seepp.language.grammar import COLORS, Obj
    from seepp.language.planner import Planner

    planner = Planner(model)
    scene = [Obj(COLORS[i], ch) for i, ch in enumerate("MATEQZ")]
    table = Table(title="seepp bench plan (CPU)")
    for column in ("mode", "plans", "s", "plans/s"):
        table.add_column(column, justify="left" if column == "mode" else "right")
    for mode, batch, constrained in (("greedy, free", 1, False), ("greedy, constrained", 1, True),
                                     ("sampled x8, constrained", 8, True)):
        start = time.perf_counter()
        calls = max(1, plans // batch)
        for i in range(calls):
            planner.plan("MATE", scene, batch, seed=i, constrained=constrained)
        seconds = time.perf_counter() - start
        table.add_row(mode, str(calls * batch), f"{seconds:.2f}", f"{calls * batch / seconds:.1f}")
    Console().print(table)


@bench_app.command("render")
def bench_render_command(params: Path = ParamsOption, videos: int = typer.Option(4, help="videos per mode"),
                         as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Videos/s, frames/s and peak memory of rendering, keyframe-only and dense."""
    from seepp.bench import bench_render

    if videos < 1:
        raise SeeppError("--videos must be at least 1")
    headers = {"mode": "mode", "videos": "videos", "frames": "frames", "seconds": "s", "videos_per_s": "videos/s",
               "frames_per_s": "frames/s", "image_size": "px", "peak_rss_mib": "peak MiB"}
    _print_rows("seepp bench render (one process)", bench_render(load_params(params), videos), headers, as_json)


@bench_app.command("ocr")
def bench_ocr_command(model: Path = typer.Option(OCR_DIR, help="OCR folder"),
                      manifests: Path = typer.Option(MANIFEST_DIR, help="manifest folder (frames to read)"),
                      frames: int = typer.Option(256, help="keyframes to read"),
                      as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Frames/s and peak memory of the OCR reading frames on the CPU, one at a time and in batches."""
    from seepp.bench import bench_ocr

    if frames < 1:
        raise SeeppError("--frames must be at least 1")
    headers = {"batch": "batch", "frames": "frames", "seconds": "s", "frames_per_s": "frames/s",
               "peak_rss_mib": "peak MiB"}
    _print_rows("seepp bench ocr (CPU)", bench_ocr(model, manifests, frames), headers, as_json)


@bench_app.command("train")
def bench_train_command(params: Path = ParamsOption,
                        manifests: Path = typer.Option(MANIFEST_DIR, help="manifest folder"),
                        steps: int = typer.Option(5, help="training steps per model (after one warm-up step)"),
                        encoder: Path = typer.Option(TEXT_ENCODER_DIR, help="text encoder folder (for ECSM)"),
                        as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Training frames/s of each video model (forward + backward + Adam) at the params' sizes, and peak memory."""
    from seepp.bench import bench_train

    if steps < 1:
        raise SeeppError("--steps must be at least 1")
    headers = {"model": "model", "parameters": "parameters", "batch": "batch", "frames": "frames", "seconds": "s",
               "frames_per_s": "frames/s", "peak_mib": "peak MiB"}
    _print_rows(f"seepp bench train ({_device_name()})", bench_train(load_params(params), manifests, steps, encoder),
                headers, as_json)


@bench_app.command("imagine")
def bench_imagine_command(model: Path = typer.Option(VIDEO_DIR, help="video model folder"),
                          manifests: Path = typer.Option(MANIFEST_DIR, help="manifest folder"),
                          repeats: int = typer.Option(5, help="timed runs per row"),
                          as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Seconds to imagine a 4-step plan, 1 and 8 samples at once."""
    from seepp.bench import bench_imagine

    if repeats < 1:
        raise SeeppError("--repeats must be at least 1")
    headers = {"model": "model", "samples": "samples", "frames": "frames", "seconds": "s", "peak_mib": "peak MiB"}
    _print_rows(f"seepp bench imagine ({_device_name()})", bench_imagine(model, manifests, repeats), headers, as_json)


def _device_name() -> str:
    from seepp.training import device

    return "GPU" if device().type == "cuda" else "CPU"


def _print_rows(title: str, rows: list[dict], headers: dict[str, str], as_json: bool):
    if as_json:
        typer.echo(json.dumps(rows, indent=2))
        return
    table = Table(title=title)
    for key in rows[0]:
        table.add_column(headers[key], justify="left" if key in ("mode", "model") else "right")
    for row in rows:
        table.add_row(*(str(v) for v in row.values()))
    Console().print(table)


@app.command()
def ablate(models: str = typer.Option(",".join(MODELS), help="video models, comma-separated"),
           splits: str = typer.Option(",".join(SPLITS), help="splits, comma-separated"),
           modes: str = typer.Option("keyframe", help="keyframe and/or dense, comma-separated"),
           profile: str = typer.Option(None, help="a profile in profiles/ under every experiment (e.g. ci)"),
           jobs: int = typer.Option(1, help="experiments run at once"),
           run: bool = typer.Option(True, help="--no-run: only save the finished experiments of these names")):
    """Every model on every split as DVC experiments: queue them, run the queue, save each run's results under
    reports/runs/, then write the report. The combination the workspace already has is left to `dvc repro`."""
    from seepp import profiles
    from seepp.evaluate import FIGURES_DIR, TABLES
    from seepp.evaluate.ablation import combinations, run_name, run_queue, save_runs
    from seepp.evaluate.report import write_report

    params = load_params(PARAMS_FILE)
    own = run_name(params.get("model"), params.get("split"), params.get("video", {}).get("mode", "keyframe"))
    runs = combinations(*(value.split(",") for value in (models, splits, modes)))
    if not profile:
        runs = [(name, arguments) for name, arguments in runs if name != own]
    if not runs:
        raise SeeppError(f"nothing to run: {own} is the workspace's own run (`dvc repro`)")
    if run:
        run_queue(Path.cwd(), runs, profiles.set_arguments(profile) if profile else [], jobs, typer.echo)
    failed = save_runs(Path.cwd(), [name for name, _ in runs], typer.echo)
    found = write_report(Path.cwd(), TABLES, FIGURES_DIR)
    typer.echo(f"{TABLES}: {len(found)} evaluated run(s)")
    if failed:
        raise SeeppError(f"experiments that did not finish: {', '.join(failed)} (`dvc queue logs NAME` says why)")


@app.command()
def check(update: bool = typer.Option(False, "--update", help="write the baseline from the metrics on disk instead"),
          baseline: Path = typer.Option(BASELINE, help="the committed baseline"),
          floors: Path = typer.Option(FLOORS, help="the key metrics' floors")):
    """CI's gate, after `seepp repro --profile ci`: what moved against the committed baseline, and whether the key
    metrics (planner task success, OCR on the ground truth, ECSM's final-frame letters) keep their floors."""
    from seepp.baseline import check as run_check
    from seepp.baseline import write_baseline

    if update:
        written = write_baseline(Path.cwd(), baseline)
        typer.echo(f"{baseline}: {sum(map(len, written['metrics'].values()))} metrics at {written['commit'][:10]}")
        return
    moved, broken = run_check(Path.cwd(), baseline, floors)
    if moved:
        table = Table(title=f"metrics that moved against {baseline}")
        for header in ("file", "metric", "baseline", "now", "change"):
            table.add_column(header)
        for row in moved:
            table.add_row(row["file"], row["key"], *("-" if row[k] is None else str(row[k])
                                                     for k in ("old", "new", "change")))
        Console().print(table)
    else:
        typer.echo(f"no metric moved against {baseline}")
    for line in broken:
        typer.echo(line, err=True)
    if broken:
        raise SeeppError(f"{len(broken)} key metric(s) below their floors in {floors}")
    typer.echo(f"every key metric keeps its floor ({floors})")


@app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
def repro(ctx: typer.Context, profile: str = typer.Option(None, help="a profile in profiles/ (e.g. ci, paper)")):
    """Run the DVC pipeline: `dvc repro`, or `dvc exp run -S ...` with a profile's overrides."""
    from seepp import profiles
    from seepp.evaluate.ablation import dvc_environment

    command = ["dvc", "exp", "run", *profiles.set_arguments(profile)] if profile else ["dvc", "repro"]
    command += ctx.args
    typer.echo("$ " + " ".join(command), err=True)
    code = subprocess.call(command, env=dvc_environment())
    if code:
        raise SeeppError(f"{command[0]} {command[1]} failed (exit {code})")


def main():
    run_or_exit(app)


if __name__ == "__main__":
    main()
