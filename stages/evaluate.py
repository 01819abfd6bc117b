"""DVC stage `evaluate`: the trained video model on its split's test videos -> metrics/video.json.

Image metrics against the ground truth (ground-truth plan), and the OCR's reading of the
imagined keyframes against the planner's plan (the full See-PP pipeline); the
per-keyframe curve for `dvc plots` (the paper's Fig. 5), a few sample GIFs to MLflow, and
the showcase every run imagines alike (reports/showcase/: the report's figures and gallery).
"""

import tempfile
from pathlib import Path

from seepp.config import MANIFEST_DIR, load_params, require, section
from seepp.data.manifest import read_frames, read_videos
from seepp.data.splits import split_name, train_test
from seepp.errors import SeeppError, run_or_exit
from seepp.evaluate import KEYFRAME_PLOT, SHOWCASE_DIR, VIDEO_METRICS
from seepp.evaluate.evaluate import evaluate_model
from seepp.evaluate.image_metrics import Lpips
from seepp.evaluate.showcase import showcase_videos, write_showcase
from seepp.files import write_json
from seepp.language.planner import Planner
from seepp.ocr import OCR_DIR
from seepp.ocr.model import OcrReader
from seepp.progress import progress_bar
from seepp.tracking import tracked_run
from seepp.video import VIDEO_DIR
from seepp.video.imagine import VideoPredictor
from seepp.viz import side_by_side_gif


def main():
    params = load_params()
    split = split_name(params)
    n_samples = require(section(params, "evaluate"), "samples", int, "evaluate")
    per_split = require(section(params, "evaluate"), "showcase", int, "evaluate")
    if n_samples < 1 or per_split < 0:
        raise SeeppError("params: evaluate.samples must be at least 1 and evaluate.showcase at least 0")
    predictor = VideoPredictor(VIDEO_DIR)
    if predictor.kind != params.get("model"):
        raise SeeppError(f"{VIDEO_DIR} holds a {predictor.kind} model but params say model={params.get('model')}: "
                         "run `dvc repro train`")
    videos = read_videos(MANIFEST_DIR).to_pylist()
    _, test = train_test(videos, split)
    planner = Planner(Path("models/planner")) if predictor.needs_plan else None
    lpips = Lpips.load()
    with tracked_run("evaluate", {"seed": params["seed"], "split": split, "model": predictor.kind,
                                  "evaluate": params["evaluate"]}) as run:
        frames = read_frames(MANIFEST_DIR)
        with progress_bar(f"evaluate {predictor.kind}", total=len(test)) as advance:
            metrics, curve, samples = evaluate_model(predictor, OcrReader(OCR_DIR), planner, test, frames,
                                                     n_samples, params["seed"], lpips, advance)
        write_showcase(predictor, planner, showcase_videos(videos, per_split), frames, params["seed"], SHOWCASE_DIR)
        metrics = {"model": predictor.kind, "split": split, **metrics}
        run.log_metrics(metrics)
        with tempfile.TemporaryDirectory() as tmp:
            for sample in samples:
                path = Path(tmp) / f"{sample['video_id']}.gif"
                side_by_side_gif([sample["truth"], sample["imagined"]], ["truth", predictor.kind], path)
                run.client.log_artifact(run.run_id, str(path), "samples")
    write_json(VIDEO_METRICS, metrics)
    write_json(KEYFRAME_PLOT, curve)
    image = metrics["image_vs_truth"]["mean_over_samples"]
    print(f"evaluate: {predictor.kind} on the {split} split, SSIM {image['ssim']}, PSNR {image['psnr']}, "
          f"final-frame letters {metrics['final_frame_letter']['accuracy']}%")


if __name__ == "__main__":
    run_or_exit(main)
