"""DVC stage `train`: manifests (+ the text encoder) -> models/video, metrics/train.json.

Trains the video model `model` names on the training side of `split`, in `video.mode`, but
for `video.held_out` of its videos, whose errors it logs each epoch.
Runs as one process (`dvc repro`) or data-parallel (`torchrun --nproc_per_node 2
stages/train.py`); killed and re-run, it resumes from its last checkpoint.
"""

import os
from contextlib import nullcontext

from seepp.core.errors import run_stage
from seepp.core.files import write_json, write_metrics
from seepp.core.params import as_mapping, load_params
from seepp.core.paths import MANIFEST_DIR, TRAIN_LOSS_PLOT, TRAIN_METRICS, VIDEO_DIR, curve_file
from seepp.core.registry import MODELS
from seepp.core.tracking import tracked_run
from seepp.data.manifest import read_frames, read_videos
from seepp.data.splits import train_test
from seepp.text.encoders import read_spec
from seepp.video.conditioning import Conditioner
from seepp.video.data import read_sequences
from seepp.video.held_out import hold_out, loss_curve, step_curve
from seepp.video.train import train_video


def main():
    params = load_params()
    video, split = params.video, params.split
    train, _ = train_test(read_videos(MANIFEST_DIR).to_pylist(), split)
    spec = read_spec() if MODELS[video.model][0] == "text_encoder" else None
    conditioner = Conditioner.build(video.model, train, spec)
    fit, held = hold_out(train, video.held_out, video.seed)
    frames = read_frames(MANIFEST_DIR)
    data = read_sequences(frames, fit, video.mode)
    held_out = read_sequences(frames, held, video.mode) if held else None
    logged = {"seed": video.seed, "train_seed": video.train_seed, "split": split, "model": video.model,
              "video": as_mapping(video)}
    rank = int(os.environ.get("RANK", "0"))  # under torchrun, rank 0 alone tracks and writes
    with tracked_run("train", logged) if rank == 0 else nullcontext() as run:
        metrics = train_video(video, data, conditioner, VIDEO_DIR, run, held_out=held_out)
        if rank != 0:
            return
        history, held_history = metrics.pop("history"), metrics.pop("held_out_history")
        metrics = {"split": split, **metrics, "encoder": (spec or {}).get("identity", MODELS[video.model][0])}
        run.log_metrics(metrics)
        run.log_model(VIDEO_DIR, "video", kind=video.model)
    write_metrics(TRAIN_METRICS, metrics, first=("held_out", "final_loss", "final_mse"))
    write_json(TRAIN_LOSS_PLOT, loss_curve(history, held_history, metrics["steps"] // metrics["epochs"]))
    write_json(curve_file("train"), step_curve(history, held_history))
    print(f"train: {video.model} on the {split} split, {metrics['steps']} steps, final mse {metrics['final_mse']}, "
          f"{metrics['frames_per_second']} frames/s")
    if held := metrics.get("held_out"):
        print(f"train: {held['videos']} held-out videos: teacher-forced mse {held['mse']}; imagined {held['rollout_mse']} "
              f"(copying the initial frame: {held['copy_initial_mse']})")


if __name__ == "__main__":
    run_stage(main)
