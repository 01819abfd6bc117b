"""metrics/headline.json: the few numbers a reader compares between runs, flat and short-named, the only
file `dvc metrics show`, `dvc metrics diff` and `dvc exp show` read by default, so each prints a run in
one line. The detailed metrics stay in the other metrics/*.json files (outputs of their stages, with
their sidecars): `dvc metrics show metrics/video.json` prints one of them.
"""

from __future__ import annotations

import json
from pathlib import Path

from seepp.core.files import write_json
from seepp.core.numbers import flatten
from seepp.core.paths import PLANNER_METRICS, SPELL_METRICS, VIDEO_METRICS

HEADLINE_METRICS = Path("metrics/headline.json")  # here, not in seepp.core.paths, which every stage imports
IMAGINED = "success.imagined_k"  # the loop's imagination check at K plans, one key per K the spell stage scores

# key: (metrics file, dotted path in it; None: found as IMAGINED says). Percent but for SSIM.
HEADLINE = {
    # the final imagined board's letter & color by the independent judge, along the constrained planner's plans
    "board_judge": (VIDEO_METRICS, "ocr_vs_plan.final_board.by_judge.both"),
    # the judge on the true final boards of the same test videos: the most board_judge can be
    "board_ceiling": (VIDEO_METRICS, "readers.ground_truth_final.by_judge.both"),
    # spelled in pybullet with the imagination check at the largest K scored, the OCR as the loop's reader
    "loop_imagined": (SPELL_METRICS, None),
    # spelled in pybullet by the greedy free plan alone
    "loop_free": (SPELL_METRICS, "success.free_plan.success"),
    # the free planner's task success on the unique test words (the paper's measure)
    "planner_task": (PLANNER_METRICS, "free.test_words.task_success"),
    # imagined keyframes against the truth, and the initial frame copied as every keyframe (what ssim must beat)
    "ssim": (VIDEO_METRICS, "image_vs_truth.mean_over_samples.ssim"),
    "ssim_copy": (VIDEO_METRICS, "copy_initial.image_vs_truth.mean_over_samples.ssim"),
}


def _numbers(root: Path, name: Path) -> dict:
    path = Path(root) / name
    return flatten(json.loads(path.read_text())) if path.is_file() else {}


def headline(root: Path) -> dict[str, float | None]:
    """HEADLINE's numbers of the run in `root`; null where its stage wrote none (a model told no plan has no
    letter & color board, a run without the spell stage no loop)."""
    files = {name: _numbers(root, name) for name in {file for file, _ in HEADLINE.values()}}
    values = {}
    for key, (file, dotted) in HEADLINE.items():
        if dotted is None:  # the imagination check at the largest K scored
            checks = [k for k in files[file] if k.startswith(IMAGINED) and k.endswith(".success")]
            dotted = max(checks, key=lambda k: int(k[len(IMAGINED):].split(".")[0]), default=None)
        values[key] = files[file].get(dotted)
    return values


def write_headline(root: Path, path: Path) -> dict[str, float | None]:
    values = headline(root)
    write_json(Path(root) / path, values)
    return values
