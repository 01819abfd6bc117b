"""The robustness suite's scores: on each condition's fresh scenes, each reader on the true final board
(its ceiling there), `ecsm_copy`'s imagined final board along the constrained plan (by the judge, and by
the judge on the slots it reads right on the truth), and the see-plan-predict-act loop in pybullet (the
free plan, the symbolic check and the imagination check on the same scenes, paired). Each condition's
score beside the matched control's, as a relative drop with a 95 % interval (scenes resampled).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from seepp.core.errors import SeeppError
from seepp.core.numbers import percent
from seepp.core.options import option
from seepp.core.stats import wilson
from seepp.experiments.robustness import AXES, SEED_RANGES, STRENGTHS, Condition, conditions, render_condition
from seepp.sim.shifted import Look

METRICS, LOST_DIR = Path("metrics/robustness.json"), Path("reports/robustness")
OPTIONS_FILE = Path("robustness/params.yaml")  # the robustness pipeline's own (robustness/dvc.yaml)
TARGETS = {"mild": 10.0, "strong": 25.0}  # the most relative drop (percent) of each strength
DROPPED = ("loop", "board_where_readable")  # the measures whose drop the targets bound
HOW = {
    "ocr_ceiling": "the OCR on the true final board: slots whose letter and color it reads right",
    "judge_ceiling": "the independent judge on the true final board, as the OCR above",
    "board_by_judge": "ecsm_copy's imagined final board along the constrained planner's plan (given the scene's "
                      "true objects, as evaluate plans its headline), one z sample: slots the judge reads as planned",
    "board_where_readable": "the same, counted only on the slots the judge reads right on the true final board, so a "
                            "judge that fails on the shift neither hides nor fakes a drop",
    "inventory": "scenes whose initial frame's OCR inventory is the scene's objects exactly",
    "loop": "the loop spelled the word in pybullet: of the first K plans the one whose imagined final board the OCR "
            "reads as the word and the plan (K = the largest spell check), the OCR as its reader",
    "free_plan": "the greedy free plan on the OCR's inventory, executed as written: the planner alone",
    "symbolic": "of the first K plans, the first valid for the word on the OCR's inventory (no imagining)",
    "drop": "relative drop from the control, 100 * (1 - condition / control), with the 2.5 and 97.5 percentiles "
            "of 2000 draws resampling each side's scenes; target: at most 10 % (mild), 25 % (strong)",
}


@dataclass(frozen=True)
class Models:
    """What the suite runs: the video model, the planner, the OCR (the loop's reader), the judge."""
    predictor: object
    planner: object
    ocr: object
    judge: object
    imagine: object

    @classmethod
    def load(cls, video_dir: Path, planner_dir: Path, ocr_dir: Path, judge_dir: Path, expected: str) -> Models:
        from seepp.agent.spell import predictor_imagine
        from seepp.ocr.model import OcrReader
        from seepp.planner.decoding import Planner
        from seepp.video.imagine import VideoPredictor

        predictor = VideoPredictor(video_dir, expected=expected)
        return cls(predictor, Planner(planner_dir), OcrReader(ocr_dir), OcrReader(judge_dir, stage="judge"),
                   predictor_imagine(predictor))


@dataclass(frozen=True)
class RobustnessOptions:
    scenes: int = option(80, "fresh scenes per condition (the control and each axis at each strength); 200 tell "
                             "a 10 % drop, in about 65 minutes on 2 cores", low=1)
    axes: tuple[str, ...] = option(tuple(AXES), "the axes to run", choices=tuple(AXES))
    k: int = option(8, "plans per scene, as spell.k", low=1)
    check: int = option(8, "the K the loop's checks are scored at (at most k)", low=1)
    lost_pictures: int = option(4, "lost scenes pictured per condition (reports/robustness/)", low=0)
    seeds: str = option("suite", "suite: the committed suite's scenes; tuning: the same conditions on seeds of "
                                 "their own, where a fix is chosen (never on the suite's)", choices=tuple(SEED_RANGES))


def read_options(path: Path = OPTIONS_FILE, **overrides) -> RobustnessOptions:
    """The suite's options file, checked as params.yaml is, with `overrides` (the CLI's) on top."""
    from seepp.core.options import parse, read_params_file

    mapping = read_params_file(path) | {k: v for k, v in overrides.items() if v is not None}
    options = parse(RobustnessOptions, mapping, "", {})
    if options.check > options.k:
        raise SeeppError(f"{path}: check must be at most k, got check={options.check}, k={options.k}")
    return options


def options_text() -> str:
    """robustness/params.yaml as the defaults write it (a test compares)."""
    from seepp.core.options import options_yaml

    return options_yaml(RobustnessOptions(), ["# The robustness suite's options (robustness/dvc.yaml; `seepp robust` "
                                              "overrides them). Written by", "# seepp.experiments.robustness_suite."
                                              "options_text() from RobustnessOptions."])


def _share(hits: int, total: int) -> dict:
    return {"percent": percent(hits, total), "interval": list(wilson(hits, total) or []), "hits": hits,
            "of": total}


def _look_text(looks: tuple[Look, ...]) -> list[dict]:
    default = Look()
    return [{f.name: getattr(look, f.name) for f in fields(Look) if getattr(look, f.name) != getattr(default, f.name)}
            for look in looks]


def score_condition(models, condition: Condition, data, render, split: str, options: RobustnessOptions, seed: int,
                    workers: int, advance=lambda n=1: None, lost: list | None = None) -> tuple[dict, dict]:
    """-> (the condition's scores, its per-scene outcomes for the drops); into `lost` the scenes the loop lost."""
    from seepp.agent.evaluate import evaluate_spelling
    from seepp.core.workers import map_forked
    from seepp.evaluation.board_reading import final_board_reading
    from seepp.sim.shifted import ShiftedWorld
    from seepp.video.data import read_sequences

    n = options.scenes
    videos, frames = render_condition(condition, data, render, split, n, workers, advance, options.seeds)
    truth = read_sequences(frames, videos, "keyframe").frames.permute(0, 1, 3, 4, 2).numpy()  # [n, T, H, W, 3]
    boards = map_forked(lambda i: final_board_reading(models.predictor, models.planner, models.ocr, models.judge,
                                                      videos[i], truth[i], 1, seed + i), n, workers, advance)
    world = ShiftedWorld(64, condition.looks[0])  # a lost scene's pybullet frame in the condition's look
    spelled = {}
    try:
        loop = evaluate_spelling(models.planner, models.ocr, models.imagine, world, videos, [t[0] for t in truth],
                                 options.k, (options.check,), seed, advance, workers, lost=lost, per_scene=spelled)
    finally:
        world.close()
    totals = {name: [sum(b[name][key] for b in boards) for key in ("both", "slots")] for name in boards[0]}
    ways = loop["success"]
    k = options.check
    measured = {"loop": f"imagined_k{k}", "free_plan": "free_plan", "symbolic": f"symbolic_k{k}"}
    scores = {
        "scenes": n, "words": condition.words, "looks": _look_text(condition.looks),
        "ocr_ceiling": _share(*totals["ocr_ceiling"]), "judge_ceiling": _share(*totals["judge_ceiling"]),
        "board_by_judge": _share(*totals["judge"]), "board_where_readable": _share(*totals["judge_where_readable"]),
        "inventory": _share(loop["seen"]["scenes"], n),
        "loop": _share(ways[f"imagined_k{k}"]["successes"], n),
        "free_plan": _share(ways["free_plan"]["successes"], n),
        "symbolic": _share(ways[f"symbolic_k{k}"]["successes"], n),
        "paired": {"loop_vs_free_plan": loop["paired"][f"imagined_k{k}_vs_free_plan"],
                   "loop_vs_symbolic": loop["paired"][f"imagined_k{k}_vs_symbolic_k{k}"]},
        # each scene's outcome, 1 spelled, so another run on the same scenes is compared scene by scene
        "per_scene": {"videos": [v["video_id"] for v in videos]} | {
            measure: "".join(str(int(bool(x))) for x in spelled[way]) for measure, way in measured.items()},
    }
    outcomes = {"loop": np.array(spelled[measured["loop"]], float),
                "board_where_readable": np.array([[b["judge_where_readable"]["both"], b["judge_where_readable"]["slots"]]
                                                  for b in boards], float)}
    return scores, outcomes


def _rate(values: np.ndarray) -> float:
    """A share of scenes (one value each) or of slots (hits, slots per scene: a ratio of sums)."""
    if values.ndim == 1:
        return float(values.mean()) if len(values) else float("nan")
    return float(values[:, 0].sum() / values[:, 1].sum()) if values[:, 1].sum() else float("nan")


def relative_drop(control: np.ndarray, shifted: np.ndarray, strength: str, seed: int = 0, draws: int = 2000) -> dict:
    """100 * (1 - shifted / control) with its bootstrap interval (each side's scenes resampled on their own)."""
    base, got = _rate(control), _rate(shifted)
    rng = np.random.default_rng(seed)
    drops = []
    for _ in range(draws):
        c = _rate(control[rng.integers(len(control), size=len(control))])
        s = _rate(shifted[rng.integers(len(shifted), size=len(shifted))])
        if c > 0 and not np.isnan(s):  # a draw of scenes with no slot to count says nothing
            drops.append(100 * (1 - s / c))
    drop = 100 * (1 - got / base) if base > 0 else None
    interval = [round(float(np.percentile(drops, q)), 2) for q in (2.5, 97.5)] if drops else []
    return {"percent": None if drop is None else round(drop, 2), "interval": interval, "target": TARGETS[strength],
            "meets": drop is not None and drop <= TARGETS[strength]}


def run_suite(models, data, render, split: str, options: RobustnessOptions, seed: int, workers: int,
              progress, lost_dir: Path | None = None, strengths: tuple[str, ...] = STRENGTHS) -> dict:
    """Every condition of `options.axes` -> metrics/robustness.json's content; lost scenes pictured into
    lost_dir/CONDITION/ (seepp.evaluation.failures) when given."""
    from seepp.evaluation.failures import write_lost_scenes

    results, per_scene = {}, {}
    for condition in conditions(options.axes, strengths):
        lost = [] if lost_dir is not None else None
        with progress(condition.name, 3 * options.scenes) as advance:
            results[condition.name], per_scene[condition.name] = score_condition(
                models, condition, data, render, split, options, seed, workers, advance, lost)
        if lost_dir is not None:
            write_lost_scenes(lost[:options.lost_pictures], lost_dir / condition.name, models.predictor.kind, split,
                              options.check)
    axes = {}
    for axis in options.axes:
        axes[axis] = {}
        for strength in strengths:
            name = AXES[axis][strength].name
            drops = {m: relative_drop(per_scene["control"][m], per_scene[name][m], strength) for m in DROPPED}
            axes[axis][strength] = results[name] | {"drop": drops}
    return {"how": HOW, "model": models.predictor.kind, "split": split, "options": asdict(options),
            "control": results["control"], "axes": axes}
