"""DVC stage `judge`: data/sides -> models/judge, metrics/judge.json: the independent judge.

A reader of the OCR's architecture trained on data/sides' judge scenes alone: rendered frames of
words outside the dataset, distractors of any letter, no copied or pasted letter and no model's
output, so it learns nothing of how a video model draws and no test or validation scene. Its
epoch is the one that reads the validation sides best, chosen before it reads any imagined frame.
Tables II and III take their headline numbers from it (the evaluate stage).
"""

from seepp.core.errors import run_stage
from seepp.core.files import write_json, write_metrics
from seepp.core.params import as_mapping, load_params
from seepp.core.paths import JUDGE_DIR, JUDGE_METRICS, SIDES_DIR, curve_file
from seepp.core.tracking import tracked_run
from seepp.data.keyframes import frame_set
from seepp.data.sides import side_videos, validation_keyframes
from seepp.ocr.evaluate import board_scores, inventory_scores
from seepp.ocr.model import OcrReader
from seepp.ocr.train import train_ocr


def main():
    params = load_params()
    videos, frames = side_videos(SIDES_DIR, "judge")
    with tracked_run("judge", {"seed": params.seed, "judge": as_mapping(params.judge)}) as run:
        training = train_ocr(frame_set(frames, videos), params.judge, JUDGE_DIR, run,
                             validation=validation_keyframes(SIDES_DIR))
        judge = OcrReader(JUDGE_DIR, stage="judge")
        metrics = {"trained_on": f"data/sides/judge: {len(videos)} fresh rendered videos, no copied letter",
                   "validation": {}}
        for split in ("random", "unseen"):
            keyframes = validation_keyframes(SIDES_DIR, (split,))
            readings = judge.read(keyframes.images)
            board, inventory = board_scores(readings, keyframes.boards), inventory_scores(readings, keyframes.scenes)
            metrics["validation"][split] = {"occupied_slots": board["occupied_slots"],
                                            "empty_slots_read_empty": board["empty_slots_read_empty"],
                                            "inventory_exact": inventory["exact_match"]}
        metrics["training"] = training
        run.log_model(JUDGE_DIR, "judge")
        run.log_metrics(metrics)
    write_metrics(JUDGE_METRICS, metrics, first=("validation",))
    write_json(curve_file("judge"), run.curve())
    summary = ", ".join(f"{split} {m['occupied_slots']['both']}% of {m['occupied_slots']['slots']}"
                        for split, m in metrics["validation"].items())
    print(f"judge: validation board letters read right (letter & color): {summary}; epoch {training['epoch_kept']}")


if __name__ == "__main__":
    run_stage(main)
