"""`seepp plan`, `imagine`, `read`, `embed`: the trained models, used one task or one frame at a time.

Each command checks its arguments before importing torch or pybullet, so a bad task, id or
path is answered at once.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from seepp.cli.app import (
    OUTPUTS,
    ParamsOption,
    app,
    at_least,
    example,
    found,
    model_at,
    note_small_models,
    print_table,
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
MAX_EMBED_CHARS = 300  # a phrase to embed; CLIP reads 77 tokens, MiniLM 256 word pieces


@app.command(short_help="Plan a task: its 4 instructions, one a line.",
             epilog=example('seepp plan "Spell the word MATE" --seed 3',
                            "seepp plan mate --scene v00007 --num-plans 4"))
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
    """Plan a task: the 4 instructions, one a line, in the grammar's exact templates.

    A scene-aware planner (every profile's) plans for the objects of a scene: give one of --scene, --image
    and --seed."""
    task, word = task_of(task)
    at_least(num_plans, 1, "--num-plans", MAX_PLANS)
    at_least(sample_seed, 0, "--sample-seed")
    if sum(x is not None for x in (scene, image, seed)) > 1:
        raise SeeppError("give one of --scene, --image and --seed, not several")
    if seed is not None:
        at_least(seed, 0, "--seed")
    _require_file(image, "--image")
    found(model, "--model")
    from seepp.core.plans import is_valid, missing_letters
    from seepp.data.manifest import video_objects
    from seepp.planner.decoding import Planner
    from seepp.sim.scene import scene_for_seed

    objects, where = None, None
    if scene:
        row = video_row(scene, found(manifests, "--manifests"), ["objects"])
        objects, where = video_objects(row), f"the scene of {scene}"
    elif image:
        objects, where = list(_read_frame(image, ocr, "--ocr").inventory), f"the scene in {image} (as the OCR reads it)"
    elif seed is not None:
        objects = [p.obj for p in scene_for_seed(word, seed).placements]
        where = f"the scene sampled from seed {seed}"
    if objects is not None and (missing := missing_letters(word, objects)):
        raise SeeppError(f"{where} lacks {', '.join(missing)}: {word} cannot be spelled there")
    note_small_models()
    planner = Planner(model_at(model, "--model"))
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


@app.command(short_help="Plan a task, then imagine it with the video model.",
             epilog=example('seepp imagine "Spell the word MATE" --seed 3 --out outputs/mate.gif'))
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
    from seepp.video.imagine import VideoPredictor
    from seepp.video.imagine import imagine as imagine_frames

    note_small_models()
    predictor = VideoPredictor(model_at(model, "--model"))
    first, truth, objects = _start_of(word, scene, seed, manifests, predictor.mode)
    plan = _plan_for(predictor, word, objects, planner)
    imagined = imagine_frames(predictor, first, task, plan, samples, sample_seed)
    _write_imagined(imagined, truth, task, plan, predictor.kind, out, frames, tile)


def _start_of(word: str, scene: str | None, seed: int | None, manifests: Path, mode: str):
    """The first frame to imagine from, the video's own frames where there are some for this word, the objects."""
    from seepp.core.grammar import parse_task
    from seepp.data.manifest import video_objects

    if scene is None:
        from seepp.data.render import first_frame
        from seepp.sim.scene import scene_for_seed

        sampled = scene_for_seed(word, seed)
        return first_frame(sampled), None, [p.obj for p in sampled.placements]
    from seepp.video.data import video_frames

    video = video_row(scene, found(manifests, "--manifests"))
    truth = video_frames(video, manifests, mode)
    # another word than the video's: no ground truth to show
    return truth[0], truth if parse_task(video["task"]) == word else None, video_objects(video)


def _plan_for(predictor, word: str, objects: list, planner: Path):
    """The planner's plan for the word on these objects (None for a model that takes no plan), printed."""
    from seepp.core.plans import missing_letters
    from seepp.planner.decoding import Planner

    if not predictor.needs_plan:
        typer.echo(f"({predictor.kind} imagines without a plan)")
        return None
    if missing := missing_letters(word, objects):
        raise SeeppError(f"the scene lacks {', '.join(missing)}: {word} cannot be spelled there")
    (plan,) = Planner(model_at(planner, "--planner")).plan(word, objects)
    if plan is None:
        raise SeeppError("the planner's output does not parse as a plan")
    typer.echo("\n".join(action.text for action in plan))
    return plan


def _write_imagined(imagined, truth, task: str, plan, kind: str, out: Path, frames: Path | None, tile: int) -> None:
    """The GIF (the ground truth beside the samples where it has as many frames), and the PNGs."""
    from PIL import Image

    from seepp.data.viz import side_by_side_gif, step_captions

    samples = len(imagined)
    videos = ([truth] if truth is not None and len(truth) == imagined.shape[1] else []) + list(imagined)
    labels = (["truth"] if len(videos) > samples else []) + [f"{kind} {k + 1}" for k in range(samples)]
    plan_texts = None if plan is None else [action.text for action in plan]
    side_by_side_gif(videos, labels, out, tile, captions=step_captions(task, plan_texts, imagined.shape[1]))
    if frames is not None:
        for k, video in enumerate(imagined):
            for t, frame in enumerate(video):
                Image.fromarray(frame).save(frames / f"sample{k + 1}_{t:02d}.png")
    typer.echo(f"{out} ({imagined.shape[1]} frames, {samples} sample{'s' * (samples > 1)}"
               f"{', ground truth beside' if len(videos) > samples else ''})"
               + (f"; PNGs in {frames}" if frames is not None else ""))


def _require_file(path: Path | None, what: str) -> None:
    """A missing input file is named before the models load (seconds of torch imports)."""
    if path is not None and not path.is_file():
        raise SeeppError(f"{what} {path}: no such file")


def _read_frame(image: Path, model: Path, option: str):
    """The OCR's reading of an image file: the file checked first (that it is an image), then the model folder,
    then torch loads."""
    from seepp.data.frames import read_image_file

    frame = read_image_file(image)
    model_at(model, option)
    from seepp.ocr.model import OcrReader

    return OcrReader(model).read(frame[None])[0]


@app.command(short_help="Read a frame with the OCR: the board and the inventory.",
             epilog=example("seepp show v00007 --keyframe 4 --out outputs/v00007-final.png",
                            "seepp read outputs/v00007-final.png"))
def read(image: Path = typer.Argument(..., help="a frame: PNG (or any image PIL reads), square; resized to "
                                      "64x64 by area averaging if it is another size"),
         model: Path = typer.Option(OCR_DIR, help="OCR folder"),
         as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Read a frame with the OCR: the board's 4 slots (letter and color) and the scene's inventory."""
    from seepp.core.grammar import SLOTS

    _require_file(image, "the image")
    note_small_models()
    reading = _read_frame(image, model, "--model")
    if as_json:
        typer.echo(json.dumps({"image": str(image), **reading.to_json()}, indent=2))
        return
    print_table(f"board in {image}: {reading.word}", ["slot", "letter", "color", "confidence"],
                [[name, obj.letter if obj else "(empty)", obj.color if obj else "", f"{confidence:.3f}"]
                 for name, obj, confidence in zip(SLOTS, reading.board, reading.slot_confidence)],
                right=("confidence",))
    typer.echo("inventory: " + (", ".join(o.text for o in reading.inventory) or "(nothing read)"))


@app.command(short_help="A text's nearest scene objects, by the text encoder.",
             epilog=example('seepp embed "the purple F" --top 3'))
def embed(text: str = typer.Argument(..., help='e.g. "the purple F"'),
          top: int = typer.Option(5, help="how many nearest concepts to print"),
          encoder_dir: Path = typer.Option(TEXT_ENCODER_DIR, "--encoder", help="text_encoder stage's folder"),
          params: Path = ParamsOption, manifests: Path = typer.Option(MANIFEST_DIR, help="manifests (one-hot only)"),
          as_json: bool = typer.Option(False, "--json", help="print JSON")):
    """Embed a text with the pipeline's text encoder and print the nearest of the 156 scene
    objects ("the purple F", ...) by cosine similarity."""
    if not text.strip():
        raise SeeppError("the text is empty: give a phrase, e.g. \"the purple F\"")
    if len(text) > MAX_EMBED_CHARS:
        raise SeeppError(f"the text is {len(text)} characters: at most {MAX_EMBED_CHARS} (the encoders read a phrase; "
                         "CLIP's tokenizer would cut it at 77 tokens)")
    at_least(top, 1, "--top", 156)
    import torch

    from seepp.text.encoders import load_encoder, read_spec, training_concepts
    from seepp.text.glyph_clip import scene_objects_texts

    spec, concepts = read_spec(model_at(encoder_dir, "--encoder")), None
    if spec["name"] == "onehot":
        from seepp.data.manifest import read_videos
        from seepp.data.splits import train_test

        train, _ = train_test(read_videos(manifests).to_pylist(), load_params(params).split)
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
    print_table(f"{text!r} with {encoder.identity}", ["nearest", "cosine"],
                [[row["object"], f"{row['similarity']:.4f}"] for row in rows], right=("cosine",))
