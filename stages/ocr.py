"""DVC stage `ocr`: manifests -> models/ocr (board + inventory reader), metrics/ocr.json.

Trained on every ground-truth frame of the random split's training videos, whatever the
`split` param says: the judge knows all 26 letters, including those the unseen split
hides from the video models. Scored on the random split's test keyframes.
"""

from seepp.core.errors import run_stage
from seepp.core.files import write_json, write_metrics
from seepp.core.params import as_mapping, load_params
from seepp.core.paths import MANIFEST_DIR, OCR_BLUR_PLOT, OCR_DIR, OCR_METRICS
from seepp.core.tracking import tracked_run
from seepp.data.keyframes import frame_set
from seepp.data.manifest import read_frames, read_videos
from seepp.data.splits import train_test
from seepp.ocr.evaluate import evaluate
from seepp.ocr.model import OcrReader
from seepp.ocr.paste import copy_sources
from seepp.ocr.train import train_ocr


def main():
    params = load_params()
    ocr_params = params.ocr
    train, test = train_test(read_videos(MANIFEST_DIR).to_pylist(), "random")
    frames = read_frames(MANIFEST_DIR)
    with tracked_run("ocr", {"seed": params.seed, "ocr": as_mapping(ocr_params)}) as run:
        training_frames = frame_set(frames, train)
        training = train_ocr(training_frames, ocr_params, OCR_DIR, run,
                             copies=copy_sources(train, training_frames))
        test_keyframes = frame_set(frames, test, keyframes_only=True)
        metrics, blur_curve = evaluate(OcrReader(OCR_DIR), test_keyframes, ocr_params.eval_blur_sigmas)
        metrics = {"evaluated_on": f"random split, test keyframes ({len(test)} videos, {len(test_keyframes)} frames)",
                   **metrics, "training": training}
        run.log_model(OCR_DIR)
        run.log_metrics(metrics)
    write_metrics(OCR_METRICS, metrics, first=("clean",))
    write_json(OCR_BLUR_PLOT, blur_curve)
    board = metrics["clean"]["board"]
    occupied = board["occupied_slots"]  # the headline: empty slots (half of them) are read right far more easily
    print(f"ocr: letters on the board: letter {occupied['letter']}%, color {occupied['color']}% of {occupied['slots']} "
          f"occupied test slots; empty slots read empty {board['empty_slots_read_empty']}%; "
          f"inventory exact match {metrics['clean']['inventory']['exact_match']}%")


if __name__ == "__main__":
    run_stage(main)
