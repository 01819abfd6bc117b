"""DVC stage `ocr`: manifests, data/sides -> models/ocr (board + inventory reader), metrics/ocr.json.

The loop's reader. Trained on the ground-truth frames of the random split's training videos that are
on no test side of either split (the unseen split's test videos hold every F, J, Q, X the dataset
shows), and on data/sides' reader scenes, fresh scenes of words outside the dataset that hold those
letters: it reads all 26 having seen no test scene. Half its frames are shifted in the image (a camera
nearer, farther or moved, a table of another hue: seepp.ocr.world_shift). The epoch kept is the one that
reads the validation sides best; it is scored on the random split's test keyframes.
"""

from dataclasses import asdict

import pyarrow as pa

from seepp.core.errors import run_stage
from seepp.core.files import write_json, write_metrics
from seepp.core.params import as_mapping, load_params
from seepp.core.paths import MANIFEST_DIR, OCR_BLUR_PLOT, OCR_DIR, OCR_METRICS, SIDES_DIR, curve_file
from seepp.core.tracking import tracked_run
from seepp.data.keyframes import frame_set
from seepp.data.manifest import read_frames, read_videos
from seepp.data.sides import side_videos, validation_keyframes
from seepp.data.splits import train_test
from seepp.ocr.evaluate import evaluate
from seepp.ocr.model import OcrReader
from seepp.ocr.paste import CopyPainter, copy_sources
from seepp.ocr.train import train_ocr
from seepp.ocr.world_shift import WorldShift


def main():
    params = load_params()
    ocr_params = params.ocr
    train, test = train_test(read_videos(MANIFEST_DIR).to_pylist(), "random")
    train = [v for v in train if v["split_unseen"] == "train"]
    reader_videos, reader_frames = side_videos(SIDES_DIR, "reader")
    frames = read_frames(MANIFEST_DIR)
    with tracked_run("ocr", {"seed": params.seed, "ocr": as_mapping(ocr_params)}) as run:
        videos = train + reader_videos
        training_frames = frame_set(pa.concat_tables([frames, reader_frames]), videos)
        shift = WorldShift()
        training = train_ocr(training_frames, ocr_params, OCR_DIR, run,
                             paint=CopyPainter(copy_sources(videos, training_frames), ocr_params),
                             validation=validation_keyframes(SIDES_DIR), shift=shift)
        test_keyframes = frame_set(frames, test, keyframes_only=True)
        metrics, blur_curve = evaluate(OcrReader(OCR_DIR), test_keyframes, ocr_params.eval_blur_sigmas)
        metrics = {"evaluated_on": f"random split, test keyframes ({len(test)} videos, {len(test_keyframes)} frames)",
                   **metrics, "training": {"videos": len(train), "reader_side_videos": len(reader_videos),
                                           "world_shift": asdict(shift), **training}}
        run.log_model(OCR_DIR, "ocr")
        run.log_metrics(metrics)
    write_metrics(OCR_METRICS, metrics, first=("clean",))
    write_json(OCR_BLUR_PLOT, blur_curve)
    write_json(curve_file("ocr"), run.curve())
    board = metrics["clean"]["board"]
    occupied = board["occupied_slots"]  # the headline: empty slots (half of them) are read right far more easily
    print(f"ocr: letters on the board: letter {occupied['letter']}%, color {occupied['color']}% of {occupied['slots']} "
          f"occupied test slots; empty slots read empty {board['empty_slots_read_empty']}%; "
          f"inventory exact match {metrics['clean']['inventory']['exact_match']}%")


if __name__ == "__main__":
    run_stage(main)
