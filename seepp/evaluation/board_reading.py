"""One scene's imagined final board, read: what `seepp validate` and the robustness suite count per video.

The constrained planner plans the scene's task on its true objects (as `evaluate` plans its headline),
the video model imagines that plan from the true initial frame, and the judge and the OCR read the
imagined final board against the plan's board. Beside it, each reader on the true final board (its
ceiling), and the judge's reading of the imagined board on the slots it reads right on the truth: a
reader that fails on a shifted world neither hides nor fakes a drop there.
"""

from __future__ import annotations

from seepp.core.grammar import N_SLOTS, GrammarError, execute_plan, parse_action
from seepp.data.manifest import video_objects
from seepp.evaluation.plan_scores import board_counts

COUNTED = ("judge", "ocr", "judge_ceiling", "ocr_ceiling", "judge_where_readable")


def _empty() -> dict:
    return {"both": 0, "slots": 0}


def _add(total: dict, counts: dict) -> None:
    total["both"] += counts["both"]
    total["slots"] += counts["slots"]


def final_board_reading(predictor, planner, reader, judge, video: dict, truth, samples: int, seed: int) -> dict:
    """truth: the video's keyframes [T, H, W, 3] uint8 -> COUNTED's {both, slots} (letter & color right),
    the imagined ones summed over `samples` z samples imagined from `seed`. A plan that does not parse or
    execute counts every slot of every sample as missed."""
    from seepp.video.imagine import imagine

    true_board = execute_plan([parse_action(text) for text in video["plan"]])
    judged_truth = judge.read(truth[-1:])[0].board
    counts = {name: _empty() for name in COUNTED}
    _add(counts["judge_ceiling"], board_counts(true_board, judged_truth))
    _add(counts["ocr_ceiling"], board_counts(true_board, reader.read(truth[-1:])[0].board))
    readable = [slot for slot in range(N_SLOTS) if judged_truth[slot] == true_board[slot]]
    plan = [parse_action(text) for text in video["plan"]]
    if predictor.needs_plan:
        (plan,) = planner.plan(video["word"], video_objects(video), constrained=True)
    try:
        board = execute_plan(plan) if plan is not None else None
    except GrammarError:  # e.g. a letter placed twice
        board = None
    if board is None:
        for name in ("judge", "ocr"):
            counts[name]["slots"] += N_SLOTS * samples
        counts["judge_where_readable"]["slots"] += len(readable) * samples
        return counts
    imagined = imagine(predictor, truth[0], video["task"], plan, samples, seed)  # [S, T, H, W, 3]
    finals = imagined[:, -1]
    for read in judge.read(finals):
        _add(counts["judge"], board_counts(board, read.board))
        _add(counts["judge_where_readable"], board_counts([board[s] if s in readable else None
                                                           for s in range(N_SLOTS)], read.board))
    for read in reader.read(finals):
        _add(counts["ocr"], board_counts(board, read.board))
    return counts
