"""`seepp plan`, `imagine`, `read`, `embed`: the trained models, used one task or one frame at a time.

Each command checks its arguments before importing torch or pybullet, so a bad task, id or
path is answered at once.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from seepp.cli.app import (
    OUTPUTS,
    ParamsOption,
    app,
    at_least,
    found,
    note_small_models,
    task_of,
    video_row,
    writable_file,
    writable_folder,
)
from seepp.core.errors import SeeppError
from seepp.core.params import load_params
from seepp.core.paths import MANIFEST_DIR, OCR_DIR, PLANNER_DIR, TEXT_ENCODER_DIR, VIDEO_DIR

MAX_PLANS = 256  # sampled plans of one task: beyond it the batch outgrows memory for nothing
MAX_SAMPLES = 64  # imagined samples of one task, each a row of the GIF


@app.command()
def plan(task: str = typer.Argument(..., help='e.g. "Spell the word MATE" (or "spell the word mate", or "mate")'),
         num_plans: int = typer.Option(1, "--num-plans", help="sample N plans (1: the greedy plan; at most 256)"),
         scene: str = typer.Option(None, help="VIDEO_ID whose scene the scene-aware planner sees"),
         image: Path = typer.Option(None, help="or a frame (PNG) whose objects the OCR's inventory reader lists "
                                    "for the scene-aware planner"),
         seed: int = typer.Option(None, help="or a fresh scene for the word, sampled from this seed"),
         ocr: Path = typer.Option(OCR_DIR, help="OCR folder (for --image)"),
         as_json: bool = typer.Option(False, "--json", help="print JSON"),
         model: Path = typer.Option(PLANNER_DIR, help="planner folder"),
         manifests: Path = typer.Option(MANIFEST_DIR, help="manifest folder (for --scene)"),
         sample_seed: int = typer.Option(0, help="seed of the sampled plans (--num-plans > 1)"),
         free: bool = typer.Option(False, "--free", help="the language model alone, without grammar-constrained "
                                   "decoding (which only lets it write valid plans)")):
    """Plan a task: the 4 instructions, one a line, in the grammar's exact templates."""
    task, word = task_of(task)
    at_least(num_plans, 1, "--num-plans", MAX_PLANS)
    at_least(sample_seed, 0, "--sample-seed")
    if sum(x is not None for x in (scene, image, seed)) > 1:
        raise SeeppError("give one of --scene, --image and --seed, not several")
    if seed is not None:
        at_least(seed, 0, "--seed")
    _require_file(image, "--image")
    found(model, "--model")
    from seepp.data.manifest import video_objects
    from seepp.core.plans import is_valid
    from seepp.planner.decoding import Planner

    objects, where = None, None
    if scene:
        row = video_row(scene, found(manifests, "--manifests"), ["objects"])
        objects, where = video_objects(row), f"the scene of {scene}"
    elif image:
        objects, where = list(_read_frame(image, found(ocr, "--ocr")).inventory), f"the scene in {image} (as the OCR reads it)"
    elif seed is not None:
        objects, where = _sampled_objects(word, seed), f"the scene sampled from seed {seed}"
    missing = [ch for ch in sorted(set(word))
               if objects is not None and word.count(ch) > sum(o.letter == ch for o in objects)]
    if missing:
        raise SeeppError(f"{where} lacks {', '.join(missing)}: {word} cannot be spelled there")
    note_small_models()
    planner = Planner(model)
    if planner.scene_aware and objects is None:
        raise SeeppError("this planner is scene-aware: give it the scene, --scene VIDEO_ID (a dataset video's), "
                         "--image FRAME.png (the objects the OCR reads there) or --seed N (a fresh scene for the word)")
    plans = planner.plan(word, objects, num_plans, sample_seed, constrained=not free)
    result = {"task": task, **({"objects": [o.text for o in objects]} if objects is not None else {}), "plans": [{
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
def imagine(task: str = typer.Argument(..., help='e.g. "Spell the word MATE" (or "mate")'),
            scene: str = typer.Option(None, help="VIDEO_ID: start from that dataset video's first frame "
                                      "(its ground truth goes beside the imagined frames)"),
            seed: int = typer.Option(None, help="or render a fresh scene for the word from this seed"),
            out: Path = typer.Option(OUTPUTS / "imagined.gif", help="GIF to write"),
            frames: Path = typer.Option(None, help="also write every imagined frame as PNG into this folder"),
            samples: int = typer.Option(1, help=f"samples of z to imagine (at most {MAX_SAMPLES})"),
            sample_seed: int = typer.Option(0, help="seed of the z samples"),
            model: Path = typer.Option(VIDEO_DIR, help="video model folder"),
            planner: Path = typer.Option(PLANNER_DIR, help="planner folder"),
            manifests: Path = typer.Option(MANIFEST_DIR, help="manifest folder (for --scene)"),
            tile: int = typer.Option(128, help="pixels per frame in the GIF (16 to 1024)")):
    """Plan a task with the trained planner, then imagine it with the trained video model."""
    from seepp.core.grammar import parse_task

    task, word = task_of(task)
    if (scene is None) == (seed is None):
        raise SeeppError("give --scene VIDEO_ID or --seed N (a freshly rendered scene)")
    at_least(samples, 1, "--samples", MAX_SAMPLES)
    at_least(sample_seed, 0, "--sample-seed")
    at_least(tile, 16, "--tile", 1024)
    if seed is not None:
        at_least(seed, 0, "--seed")
    writable_file(out, "--out", ".gif")
    if frames is not None:
        writable_folder(frames, "--frames")
    from PIL import Image

    from seepp.data.viz import side_by_side_gif, step_captions
    from seepp.planner.decoding import Planner
    from seepp.video.imagine import VideoPredictor
    from seepp.video.imagine import imagine as imagine_frames

    note_small_models()
    predictor = VideoPredictor(found(model, "--model"))
    truth = None
    if scene is not None:
        video = video_row(scene, found(manifests, "--manifests"))
        truth, objects = scene_frames(video, manifests, predictor.mode)
        first = truth[0]
        if parse_task(video["task"]) != word:
            truth = None  # another word than the video's: no ground truth to show
    else:
        first, sampled = fresh_scene(word, seed)
        objects = [p.obj for p in sampled.placements]
    plan = None
    if predictor.needs_plan:
        missing = [ch for ch in sorted(set(word)) if word.count(ch) > sum(o.letter == ch for o in objects)]
        if missing:
            raise SeeppError(f"the scene lacks {', '.join(missing)}: {word} cannot be spelled there")
        (plan,) = Planner(found(planner, "--planner")).plan(word, objects)
        if plan is None:
            raise SeeppError("the planner's output does not parse as a plan")
        typer.echo("\n".join(action.text for action in plan))
    else:
        typer.echo(f"({predictor.kind} imagines without a plan)")
    imagined = imagine_frames(predictor, first, task, plan, samples, sample_seed)
    videos = ([truth] if truth is not None and len(truth) == imagined.shape[1] else []) + list(imagined)
    labels = (["truth"] if len(videos) > samples else []) + [f"{predictor.kind} {k + 1}" for k in range(samples)]
    plan_texts = None if plan is None else [action.text for action in plan]
    side_by_side_gif(videos, labels, out, tile, captions=step_captions(task, plan_texts, imagined.shape[1]))
    if frames is not None:
        for k, video in enumerate(imagined):
            for t, frame in enumerate(video):
                Image.fromarray(frame).save(frames / f"sample{k + 1}_{t:02d}.png")
    typer.echo(f"{out} ({imagined.shape[1]} frames, {samples} sample{'s' * (samples > 1)}"
               f"{', ground truth beside' if len(videos) > samples else ''})"
               + (f"; PNGs in {frames}" if frames is not None else ""))


def scene_frames(video: dict, manifests: Path, mode: str):
    """A dataset video's frames in the model's mode ([T, 64, 64, 3] uint8) and its objects."""
    from seepp.data.manifest import read_frames, video_objects
    from seepp.video.data import read_sequences

    sequence = read_sequences(read_frames(manifests, video["video_id"]), [video], mode)
    return sequence.frames[0].permute(0, 2, 3, 1).numpy(), video_objects(video)


def sampled_scene(word: str, seed: int):
    """A new scene for `word` from the dataset's scene sampler: the one `--seed N` names."""
    import numpy as np

    from seepp.core.grammar import COLORS
    from seepp.sim.scene import sample_scene

    return sample_scene(word, COLORS, frozenset(), np.random.default_rng(seed))


def _sampled_objects(word: str, seed: int):
    """The objects of the scene `--seed` names (`seepp imagine --seed` renders the same one)."""
    return [p.obj for p in sampled_scene(word, seed).placements]


def fresh_scene(word: str, seed: int):
    """The scene `--seed` names, rendered: its first frame [64, 64, 3] and the scene."""
    from PIL import Image

    from seepp.data.frames import to_model_frame
    from seepp.sim.world import World

    sampled = sampled_scene(word, seed)
    world = World(64)
    try:
        world.build(sampled.board, [(p.obj, p.pose) for p in sampled.placements])
        image = world.render()
    finally:
        world.close()
    return to_model_frame(Image.fromarray(image)), sampled


def _require_file(path: Path | None, what: str) -> None:
    """A missing input file is named before the models load (seconds of torch imports)."""
    if path is not None and not path.is_file():
        raise SeeppError(f"{what} {path}: no such file")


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
    from seepp.core.grammar import SLOTS

    _require_file(image, "the image")
    note_small_models()
    reading = _read_frame(image, found(model, "--model"))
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

    from seepp.text.encoders import load_encoder, read_spec, training_concepts
    from seepp.text.glyph_clip import scene_objects_texts

    at_least(top, 1, "--top", 156)
    spec, concepts = read_spec(found(encoder_dir, "--encoder")), None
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
