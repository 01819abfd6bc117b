"""DVC stage `evaluate`: the trained video model on its split's test videos -> metrics/video.json.

Image metrics against the ground truth (ground-truth plan), and the readings of the imagined
keyframes against the planner's plan (the full See-PP pipeline): the OCR's of every keyframe, the
independent judge's of the final one (the headline), each reader's ceiling on the true frames; the
per-keyframe curve for `dvc plots` (the paper's Fig. 5), a few sample GIFs to MLflow, and
the showcase every run imagines alike (reports/showcase/: the report's figures and gallery).
"""

import tempfile
from pathlib import Path

from seepp.core.errors import run_stage
from seepp.core.files import write_json, write_metrics
from seepp.core.params import as_mapping, load_params
from seepp.core.paths import (JUDGE_DIR, KEYFRAME_PLOT, MANIFEST_DIR, OCR_DIR, PLANNER_DIR, SHOWCASE_DIR, VIDEO_DIR,
                              VIDEO_METRICS, VIDEO_PER_VIDEO, WORST_BOARDS_DIR)
from seepp.core.progress import progress_bar
from seepp.core.tracking import tracked_run
from seepp.core.workers import default_workers
from seepp.data.manifest import read_frames, read_videos
from seepp.data.splits import train_test
from seepp.data.viz import side_by_side_gif, step_captions
from seepp.evaluation.failures import write_worst_boards
from seepp.evaluation.image_metrics import Lpips
from seepp.evaluation.showcase import showcase_videos, write_showcase
from seepp.evaluation.video import PER_VIDEO_HOW, evaluate_model
from seepp.ocr.model import OcrReader
from seepp.planner.decoding import Planner
from seepp.video.imagine import VideoPredictor


def main():
    params = load_params()
    split, n_samples, per_split = params.split, params.evaluate.samples, params.evaluate.showcase
    predictor = VideoPredictor(VIDEO_DIR, expected=params.model)
    videos = read_videos(MANIFEST_DIR).to_pylist()
    _, test = train_test(videos, split)
    planner = Planner(PLANNER_DIR) if predictor.needs_plan else None
    lpips = Lpips.load()
    reader, judge = OcrReader(OCR_DIR), OcrReader(JUDGE_DIR, stage="judge")
    with tracked_run("evaluate", {"seed": params.seed, "split": split, "model": predictor.kind,
                                  "evaluate": as_mapping(params.evaluate)}) as run:
        frames = read_frames(MANIFEST_DIR)
        worst = []
        with progress_bar(f"evaluate {predictor.kind}", total=len(test)) as advance:
            metrics, curve, samples = evaluate_model(predictor, reader, planner, test, frames,
                                                     n_samples, params.seed, lpips, advance,
                                                     workers=default_workers(), judge=judge, worst=worst)
        write_worst_boards(worst, WORST_BOARDS_DIR, predictor.kind, split, "judge")
        write_showcase(predictor, planner, reader, showcase_videos(videos, per_split), frames, params.seed,
                       SHOWCASE_DIR)
        per_video = metrics.pop("per_video")
        metrics = {"model": predictor.kind, "split": split, **metrics}
        run.log_metrics(metrics)
        with tempfile.TemporaryDirectory() as tmp:
            for sample in samples:
                path = Path(tmp) / f"{sample['video_id']}.gif"
                side_by_side_gif([sample["truth"], sample["imagined"]], ["truth", predictor.kind], path,
                                 captions=step_captions(sample["task"], sample["true_plan"], len(sample["truth"])))
                run.client.log_artifact(run.run_id, str(path), "samples")
    write_metrics(VIDEO_METRICS, metrics, first=("ocr_vs_plan", "final_frame_letter", "readers", "image_vs_truth",
                                                  "pipelines"))
    write_json(KEYFRAME_PLOT, curve)
    write_json(VIDEO_PER_VIDEO, {"how": PER_VIDEO_HOW, "model": predictor.kind, "split": split, "videos": per_video})
    image = metrics["image_vs_truth"]["mean_over_samples"]
    print(f"evaluate: {predictor.kind} on the {split} split, SSIM {image['ssim']}, PSNR {image['psnr']}, "
          f"final-frame letters {metrics['final_frame_letter']['accuracy']}% (OCR); final board by the judge: "
          f"{metrics['ocr_vs_plan']['final_board']['by_judge']}")


if __name__ == "__main__":
    run_stage(main)
