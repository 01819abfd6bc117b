"""The evaluate stage's work: a trained video model on the test videos of its split.

Two passes per test video:
- the ground-truth plan: imagine n samples from the first frame, score every predicted
  frame against the ground truth (MSE, PSNR, SSIM, LPIPS where it can load, ColorVideoVDP
  per video); reported as the mean over samples and as the best of the n samples (SVG-LP's
  habit: per video, the sample best on that metric), both labelled;
- the planner's plan (the full See-PP pipeline): imagine, let the OCR read each imagined
  keyframe, score it against the plan (seepp.evaluation.plan_scores). Models told no plan
  imagine the same way and are scored on the final frame's letters alone.
"""

from __future__ import annotations

import numpy as np

from seepp.core.grammar import N_KEYFRAMES, N_SLOTS, parse_action
from seepp.core.numbers import percent
from seepp.data.manifest import video_objects
from seepp.evaluation.image_metrics import ColorVideoVdp, Lpips, mse, psnr, ssim
from seepp.evaluation.plan_scores import final_letters, keyframe_counts, percentages
from seepp.video.data import read_sequences
from seepp.video.imagine import imagine

FRAME_METRICS = ("mse", "psnr", "ssim", "lpips")
HIGHER_IS_BETTER = {"mse": False, "psnr": True, "ssim": True, "lpips": False, "cvvdp_jod": True}
HOW = {
    "mse": "mean squared error per pixel, frames in [0, 1], predicted frames only",
    "psnr": "dB, peak 1 (identical frames capped at 100)",
    "ssim": "scikit-image structural_similarity over the color frame, data range 255",
    "lpips": "lpips AlexNet distance (lower is closer); n/a where torchvision's AlexNet weights are absent",
    "cvvdp_jod": "ColorVideoVDP on the whole imagined video vs the ground truth, standard_4k display, 2 keyframes "
                 "a second (dense: 2 actions a second), in JOD (10: indistinguishable); PVQA: n/a, its weights are "
                 "not available offline",
    "mean_over_samples": "per video, the mean over the n samples; then the mean over test videos",
    "best_of_n": "per video and metric, the best of the n samples on that metric; then the mean over videos",
}


def frame_scores(imagined: np.ndarray, truth: np.ndarray, lpips: Lpips | None) -> dict[str, np.ndarray]:
    """imagined [S, T, H, W, 3], truth [T, H, W, 3] -> each metric as [S, T-1] (frame 0 is given)."""
    samples, steps = imagined.shape[0], imagined.shape[1] - 1
    scores = {name: np.full((samples, steps), np.nan) for name in FRAME_METRICS}
    for s in range(samples):
        for t in range(steps):
            a, b = imagined[s, t + 1], truth[t + 1]
            scores["mse"][s, t], scores["psnr"][s, t], scores["ssim"][s, t] = mse(a, b), psnr(a, b), ssim(a, b)
        if lpips is not None:
            scores["lpips"][s] = lpips(imagined[s, 1:], truth[1:])
    return scores


def per_frame_means(per_video: list[dict[str, np.ndarray]]) -> list[dict]:
    """Each predicted frame's metrics, the mean over samples and videos ("n/a" where never computed)."""
    rows = []
    for t in range(per_video[0]["mse"].shape[1]):
        row = {"frame": t + 1}
        for name in FRAME_METRICS:
            values = np.array([v[name][:, t].mean() for v in per_video])
            row[name] = "n/a" if np.isnan(values).all() else round(float(np.nanmean(values)), 5)
        rows.append(row)
    return rows


def summarize(per_video: list[dict[str, np.ndarray]]) -> dict:
    """per video: metric -> [S] per-sample scores (a video's mean over its frames)."""
    out = {"mean_over_samples": {}, "best_of_n": {}}
    for name, higher in HIGHER_IS_BETTER.items():
        values = [v[name] for v in per_video if name in v and not np.isnan(v[name]).all()]
        if not values:
            out["mean_over_samples"][name] = out["best_of_n"][name] = "n/a"
            continue
        best = [np.nanmax(v) if higher else np.nanmin(v) for v in values]
        out["mean_over_samples"][name] = round(float(np.mean([np.nanmean(v) for v in values])), 5)
        out["best_of_n"][name] = round(float(np.mean(best)), 5)
    return out


def evaluate_model(predictor, reader, planner, test_videos: list[dict], frames, n_samples: int, seed: int,
                   lpips: Lpips | None, advance=lambda n=1: None) -> tuple[dict, list[dict], list[dict]]:
    """-> (metrics, per-keyframe curve rows, a few samples for GIFs)."""
    data = read_sequences(frames, test_videos, predictor.mode)
    vdp = ColorVideoVdp(frames_per_second=2 if predictor.mode == "keyframe" else 2 * predictor.steps_per_action)
    per_video, per_frame, counts, finals, samples, unplanned = [], [], [], [], [], 0
    keyframes = [k * predictor.steps_per_action for k in range(N_KEYFRAMES)]
    for i, video in enumerate(test_videos):
        truth = data.frames[i].permute(0, 2, 3, 1).numpy()
        truth_plan = [parse_action(text) for text in video["plan"]]
        imagined = imagine(predictor, truth[0], video["task"], truth_plan, n_samples, seed + i)
        scores = frame_scores(imagined, truth, lpips)
        per_frame.append(scores)
        per_video.append({**{name: values.mean(1) for name, values in scores.items()},
                          "cvvdp_jod": np.array([vdp(sample, truth) for sample in imagined])})
        plan = None
        if predictor.needs_plan:
            (plan,) = planner.plan(video["word"], video_objects(video))
        if predictor.needs_plan and plan is None:
            unplanned += 1
            advance()
            continue
        # a model told no plan imagines the same frames whatever the plan: reuse them
        piped = imagine(predictor, truth[0], video["task"], plan, n_samples, seed + i) if plan else imagined
        for sample in piped:
            readings = reader.read(sample[keyframes])
            if plan is not None:
                counts.append(keyframe_counts([r.board for r in readings[1:]], plan))
            finals.append(final_letters(readings[-1].board, video["word"]))
        if len(samples) < 3:
            samples.append({"video_id": video["video_id"], "task": video["task"], "truth": truth,
                            "imagined": imagined[0], "plan": [a.text for a in plan] if plan else None})
        advance()
    curve = []
    for k in range(N_SLOTS):
        row = percentages([c[k] for c in counts]) if counts else {"letter": None, "color": None, "both": None}
        curve.append({"keyframe": k + 1, **{key: row[key] for key in ("letter", "color", "both")}})
    image = summarize(per_video)
    image["per_frame"] = per_frame_means(per_frame)
    image["how"] = HOW
    metrics = {
        "test_videos": len(test_videos), "samples": n_samples, "mode": predictor.mode,
        "image_vs_truth": image,
        "ocr_vs_plan": {
            "how": "the OCR reads each imagined keyframe (planner's plan, all samples); percent of the slots the "
                   "plan has filled by that keyframe whose letter / color / both are the planned ones"
                   if predictor.needs_plan else "n/a: this model is told no plan",
            "per_keyframe": curve if counts else "n/a",
            "all_keyframes": percentages([c for video in counts for c in video]) if counts else "n/a",
            "plans_not_parsed": unplanned,
        },
        "final_frame_letter": {
            "how": "percent of the final imagined frame's 4 board slots that hold the task word's letter (OCR)",
            "accuracy": percent(sum(finals), N_SLOTS * len(finals)),
        },
    }
    return metrics, curve, samples
