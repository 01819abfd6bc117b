"""`seepp spell`: see, plan, predict, then act, on a scene from pixels (seepp.agent.spell)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from seepp.cli.app import (OUTPUTS, app, at_least, example, found, model_at, note_small_models, task_of, video_row,
                           writable_file)
from seepp.core.errors import SeeppError
from seepp.core.paths import MANIFEST_DIR, OCR_DIR, PLANNER_DIR, VIDEO_DIR

MAX_K = 64  # plans imagined for one task


@app.command(short_help="See, plan, imagine, act: spell a word in pybullet.",
             epilog=example('seepp spell "Spell the word QUIZ" --seed 2 --gif outputs/quiz.gif'))
def spell(task: str = typer.Argument(..., help='e.g. "Spell the word QUIZ" (or "quiz")'),
          seed: int = typer.Option(None, help="a fresh scene for the word, sampled from this seed (acted in)"),
          scene: str = typer.Option(None, help="or VIDEO_ID: a dataset video's scene (acted in)"),
          image: Path = typer.Option(None, help="or a frame (PNG): planned and imagined, with no scene to act in"),
          k: int = typer.Option(8, "--k", help=f"plans to imagine: the greedy free plan, then sampled ones (at most "
                                f"{MAX_K})"),
          sample_seed: int = typer.Option(0, help="seed of the sampled plans and the imagined z"),
          gif: Path = typer.Option(OUTPUTS / "spell.gif", help="GIF of the chosen plan: imagined keyframes "
                                   "beside the executed ones"),
          as_json: bool = typer.Option(False, "--json", help="print JSON"),
          model: Path = typer.Option(VIDEO_DIR, help="video model folder"),
          planner: Path = typer.Option(PLANNER_DIR, help="planner folder"),
          ocr: Path = typer.Option(OCR_DIR, help="OCR folder"),
          manifests: Path = typer.Option(MANIFEST_DIR, help="manifest folder (for --scene)")):
    """See the objects (OCR), plan K times (free decoding), imagine each plan (the video model),
    accept a plan whose imagined final board the OCR reads as the word, then execute it in
    pybullet. Exit 1 when no plan is accepted: nothing is executed."""
    task, word = task_of(task)
    if sum(x is not None for x in (seed, scene, image)) != 1:
        raise SeeppError("give one of --seed N (a fresh scene), --scene VIDEO_ID or --image FRAME.png")
    at_least(k, 1, "--k", MAX_K)
    at_least(sample_seed, 0, "--sample-seed")
    if seed is not None:
        at_least(seed, 0, "--seed")
    if image is not None and not image.is_file():
        raise SeeppError(f"--image {image}: no such file")
    writable_file(gif, "--gif", ".gif")
    for path, option in ((model, "--model"), (planner, "--planner"), (ocr, "--ocr")):
        found(path, option)
    frame, world_scene = _start(word, seed, scene, image, manifests)

    from seepp.agent.spell import act_in, predictor_imagine
    from seepp.agent.spell import spell as spell_loop
    from seepp.ocr.model import OcrReader
    from seepp.planner.decoding import Planner
    from seepp.sim.world import World
    from seepp.video.imagine import VideoPredictor

    note_small_models()
    predictor = VideoPredictor(model_at(model, "--model"))
    if not predictor.needs_plan:
        raise SeeppError(f"{predictor.kind} imagines without a plan: it cannot tell plans apart")
    world = World(64) if world_scene is not None else None
    try:
        acting = act_in(world, world_scene) if world is not None else None
        result = spell_loop(word, frame, OcrReader(model_at(ocr, "--ocr")), Planner(model_at(planner, "--planner")),
                            predictor_imagine(predictor), k, sample_seed, acting)
    finally:
        if world is not None:
            world.close()
    written = _write_gif(result, gif)
    if as_json:
        typer.echo(json.dumps({**result.to_json(), "gif": str(gif) if written else None}, indent=2))
    else:
        _print(result, gif if written else None)
    if result.chosen is None:
        if not as_json:
            typer.echo(f"error: no plan's imagined final board is its own board spelling {word}: nothing executed",
                       err=True)
        raise typer.Exit(1)


def _start(word: str, seed: int | None, scene: str | None, image: Path | None, manifests: Path):
    """The initial frame [64, 64, 3] and the scene to act in (None for an image)."""
    if image is not None:
        from seepp.data.frames import read_image_file

        return read_image_file(image), None
    if scene is not None:
        from seepp.sim.execute import scene_from_video
        from seepp.video.data import video_frames

        video = video_row(scene, found(manifests, "--manifests"))
        if video["word"] != word:
            raise SeeppError(f"{scene}'s scene was laid out for {video['word']}, not {word}: its letters may not "
                             f"spell it; give --seed N for a fresh scene")
        return video_frames(video, manifests, "keyframe")[0], scene_from_video(video)
    from seepp.data.render import first_frame
    from seepp.sim.scene import scene_for_seed

    sampled = scene_for_seed(word, seed)
    return first_frame(sampled), sampled


def _write_gif(result, gif: Path) -> bool:
    """The chosen plan imagined beside executed; none chosen, every plan's imagined keyframes side by side
    (what the check rejected, to look at). False when no plan parsed: nothing to show."""
    from seepp.data.viz import side_by_side_gif, step_captions

    if result.chosen is None:
        if not result.candidates:
            return False
        side_by_side_gif([c.keyframes for c in result.candidates],
                         [f"plan {i + 1}: {c.final.word}" for i, c in enumerate(result.candidates)], gif, 128,
                         captions=step_captions(result.task, None, len(result.candidates[0].keyframes)))
        return True
    chosen = result.candidates[result.chosen]
    videos, labels = [chosen.keyframes], ["imagined"]
    if result.outcome is not None and result.outcome.keyframes is not None:
        videos.append(result.outcome.keyframes)
        labels.append("executed")
    side_by_side_gif(videos, labels, gif, 128, captions=step_captions(result.task, [a.text for a in chosen.plan],
                                                                       len(chosen.keyframes)))
    return True


def _print(result, gif: Path | None) -> None:
    from seepp.core.grammar import board_word

    typer.echo(f"{result.task}: the OCR sees {', '.join(o.text for o in result.seen)}")
    for i, candidate in enumerate(result.candidates):
        mark = "accepted" if candidate.accepted else "rejected"
        if not candidate.accepted and candidate.final.word == result.word:  # the word, but not the plan's own board
            mark += f" (imagined {', '.join(o.text for o in candidate.final.board)}: not the plan's own board)"
        typer.echo(f"\n# plan {i + 1}: imagined boards {' '.join(r.word for r in candidate.readings)}: {mark} "
                   f"(confidence {candidate.confidence:.3f}; symbolic check {'passes' if candidate.symbolic else 'fails'})")
        typer.echo("\n".join(action.text for action in candidate.plan))
    if result.unparsed or result.duplicates:
        typer.echo(f"\n({result.unparsed} sampled plans did not parse, {result.duplicates} repeated one above)")
    if result.chosen is None:
        if gif is not None:
            typer.echo(f"\nevery plan imagined, none accepted: {gif}")
        return
    typer.echo(f"\nchosen: plan {result.chosen + 1}")
    outcome = result.outcome
    if outcome is None:
        typer.echo("no scene to act in (--image): nothing executed")
    elif not outcome.executed:
        typer.echo("executed: no (the plan names an object the scene lacks)")
    else:
        board = board_word(list(outcome.board)) if outcome.board else "two letters in one slot"
        typer.echo(f"executed in pybullet: the board reads {board}: {'success' if result.success else 'failure'}")
    typer.echo(f"{gif}")
