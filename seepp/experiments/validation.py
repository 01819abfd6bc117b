"""The validation side, where choices are made: the trained video model imagines its split's validation
videos as the `evaluate` stage imagines the test videos (the constrained planner's plans, the judge on the
final board, its ceiling on the true one), so a constant, an epoch or a threshold is chosen without a test
video. The test side is read by `evaluate` alone, to report.

`ecsm_copy`'s imagining constants can be set for one such run (`seepp validate --set ANGLE_VIEWS=6`): they
are module constants of seepp.video (its code, and so every stage's deps, unchanged), set in this process
and the workers it forks, and restored after.
"""

from __future__ import annotations

from contextlib import contextmanager

from seepp.core.errors import SeeppError

# ecsm_copy's constants read while imagining, each with the check its value must pass. ANGLE_VIEWS and
# TURN_MARGIN are read only there; the three ink constants also cut the copy the fill learns from in training,
# so a value set here is tried on a model trained with the committed one
TUNABLE = {
    "ANGLE_VIEWS": (int, lambda v: v >= 1 and 36 % v == 0, "a divisor of the reader's 36 angle bins"),
    "TURN_MARGIN": (float, lambda v: v >= 0, "at least 0"),
    "FOREIGN_INK": (float, lambda v: v > 0, "above 0"),
    "FOREIGN_SOFTNESS": (float, lambda v: v > 0, "above 0"),
    "SURE_INK": (float, lambda v: v > 0, "above 0"),
}


def parse_sets(texts: list[str]) -> dict[str, float]:
    """`NAME=VALUE` pairs, each a TUNABLE constant with a value its check accepts; one line per mistake."""
    sets = {}
    for text in texts:
        name, _, value = text.partition("=")
        if name not in TUNABLE:
            raise SeeppError(f"--set {text!r}: the constants that can be set are {', '.join(TUNABLE)} (NAME=VALUE)")
        kind, ok, needs = TUNABLE[name]
        try:
            number = kind(value)
        except ValueError:
            raise SeeppError(f"--set {text!r}: {name} takes {'a whole number' if kind is int else 'a number'}") \
                from None
        if not ok(number):
            raise SeeppError(f"--set {text!r}: {name} must be {needs}")
        sets[name] = number
    return sets


@contextmanager
def constants_set(sets: dict[str, float]):
    """For the block: each constant set in every module of seepp.video that holds it (a module that imported
    it by name holds its own binding), then restored."""
    from seepp.video import copy_model, copy_parts

    saved = []
    try:
        for name, value in sets.items():
            for module in (copy_parts, copy_model):
                if hasattr(module, name):
                    saved.append((module, name, getattr(module, name)))
                    setattr(module, name, value)
        yield
    finally:
        for module, name, value in reversed(saved):
            setattr(module, name, value)


def validate(params, sides_dir, video_dir, planner_dir, reader_dir, judge_dir, videos: int | None, samples: int,
             sets: dict[str, float], workers: int, show_progress: bool = False, split: str | None = None) -> dict:
    """The first `videos` (all: None) of the validation side of `split` (default: the model's), each imagined from seed + its index as
    `evaluate` imagines a test video, along the headline's plan: letter & color of the final board by the
    judge and by the OCR, and the judge's ceiling on the true final board. Image metrics and the other feeds
    are left to `evaluate` (they would take ten times as long)."""
    from seepp.core.numbers import percent
    from seepp.core.progress import progress_bar
    from seepp.core.workers import map_forked
    from seepp.data.sides import side_videos, validation_side
    from seepp.evaluation.board_reading import final_board_reading
    from seepp.ocr.model import OcrReader
    from seepp.planner.decoding import Planner
    from seepp.video.data import read_sequences
    from seepp.video.imagine import VideoPredictor

    predictor = VideoPredictor(video_dir, expected=params.model)
    if sets and predictor.kind != "ecsm_copy":
        raise SeeppError(f"--set applies to ecsm_copy's imagining; the model in {video_dir} is {predictor.kind}")
    side = validation_side(split or params.split)
    chosen, frames = side_videos(sides_dir, side)
    chosen = chosen[:videos]
    planner = Planner(planner_dir) if predictor.needs_plan else None
    reader, judge = OcrReader(reader_dir), OcrReader(judge_dir, stage="judge")
    data = read_sequences(frames, chosen, "keyframe")
    with constants_set(sets), progress_bar(f"validate {predictor.kind}", len(chosen), show_progress) as advance:
        per_video = map_forked(lambda i: final_board_reading(predictor, planner, reader, judge, chosen[i],
                                                       data.frames[i].permute(0, 2, 3, 1).numpy(), samples,
                                                       params.seed + i), len(chosen), workers, advance)

    def share(name: str) -> dict:
        hits, slots = (sum(counts[name][key] for counts in per_video) for key in ("both", "slots"))
        return {"both": percent(hits, slots), "slots": slots}

    missed = [video["video_id"] for video, counts in zip(chosen, per_video)
              if counts["judge"]["both"] < counts["judge"]["slots"]]
    return {"model": predictor.kind, "side": side, "videos": len(chosen), "samples": samples, "set": sets,
            "judge_final_board": share("judge"), "ocr_final_board": share("ocr"),
            "judge_ceiling": share("judge_ceiling"), "judge_missed": missed,
            "judge_hits_per_video": {video["video_id"]: counts["judge"]["both"]  # for paired tests between runs
                                     for video, counts in zip(chosen, per_video)}}
