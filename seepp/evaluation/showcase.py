"""The showcase: the same few test videos imagined by every run, for the report's figures and gallery.

Every run imagines the first `per_split` test videos (by id) of each split, whatever split
it was trained on, so the report can set the models side by side on one task (the paper's
Figs. 3 and 4) and the gallery can show each model on every showcase task. Per video, one
PNG of three rows of keyframes: the ground truth, the model along the ground-truth plan,
the model along the planner's plan; showcase.json says what each row is and what the OCR
reads on each row's final board.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from seepp.core.files import write_json
from seepp.core.grammar import N_KEYFRAMES, parse_action
from seepp.core.registry import SPLITS
from seepp.data.manifest import video_objects
from seepp.data.splits import train_test
from seepp.evaluation.records import SHOWCASE_INDEX, SHOWCASE_ROWS
from seepp.video.data import read_sequences
from seepp.video.imagine import imagine

def showcase_videos(videos: list[dict], per_split: int) -> list[tuple[str, dict]]:
    """(split, video): the first `per_split` test videos of each split, by video id."""
    chosen = []
    for split in SPLITS:
        _, test = train_test(videos, split)
        chosen += [(split, video) for video in sorted(test, key=lambda v: v["video_id"])[:per_split]]
    return chosen


def write_showcase(predictor, planner, reader, showcase: list[tuple[str, dict]], frames, seed: int,
                   out_dir: Path) -> None:
    """Imagine each showcase video (one sample, from the prior) and write its PNG and the index,
    with `reader`'s (the OCR's) reading of each row's final keyframe."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    keyframes = [k * predictor.steps_per_action for k in range(N_KEYFRAMES)]
    entries = []
    for i, (split, video) in enumerate(showcase):
        truth = read_sequences(frames, [video], predictor.mode).frames[0].permute(0, 2, 3, 1).numpy()
        by_truth = imagine(predictor, truth[0], video["task"], [parse_action(t) for t in video["plan"]], 1, seed + i)
        plan = planner.plan(video["word"], video_objects(video))[0] if predictor.needs_plan else None
        if not predictor.needs_plan:  # told no plan: the same frames whatever the plan
            by_planner = by_truth
        elif plan is None:  # the planner wrote no parsable plan: a blank row
            by_planner = np.full_like(by_truth, 255)
        else:
            by_planner = imagine(predictor, truth[0], video["task"], plan, 1, seed + i)
        rows = [truth[keyframes], by_truth[0][keyframes], by_planner[0][keyframes]]
        Image.fromarray(np.concatenate([np.concatenate(list(row), axis=1) for row in rows], axis=0)).save(
            out_dir / f"{video['video_id']}.png", optimize=True)
        finals = reader.read(np.stack([row[-1] for row in rows]))
        entries.append({"video_id": video["video_id"], "test_of": split, "task": video["task"],
                        "word": video["word"], "truth_plan": list(video["plan"]),
                        "planner_plan": [a.text for a in plan] if plan else None,
                        "final_board_read": {name: reading.to_json() for name, reading in zip(SHOWCASE_ROWS, finals)}})
    write_json(out_dir / SHOWCASE_INDEX, {"model": predictor.kind, "rows": list(SHOWCASE_ROWS), "videos": entries})
