"""The evaluate stage's work: a trained video model on the test videos of its split.

Two passes per test video:
- the ground-truth plan: imagine n samples from the first frame, score every predicted
  frame against the ground truth (MSE, PSNR, SSIM, LPIPS where it can load, ColorVideoVDP
  per video); reported as the mean over samples and as the best of the n samples (SVG-LP's
  habit: per video, the sample best on that metric), both labelled;
- the planner's plan (the full See-PP pipeline): imagine, let the OCR read each imagined
  keyframe, score it against the plan (seepp.evaluation.plan_scores). Models told no plan
  imagine the same way and are scored on the final frame's letters alone. The planner is
  fed as FEEDS says: the headline (`ocr_vs_plan`) with grammar-constrained decoding on the
  scene's true objects, and `pipelines` as a user runs it, free decoding and from pixels;
And the baseline every model must beat: copying the initial frame as every predicted frame,
scored the same two ways (`copy_initial`; the OCR reading the unchanged initial board must
come out near 0 % against the plan: a check of the judge).
"""

from __future__ import annotations

import numpy as np

from seepp.core.grammar import N_KEYFRAMES, N_SLOTS, GrammarError, execute_plan, parse_action
from seepp.core.workers import map_forked
from seepp.data.manifest import video_objects
from seepp.evaluation.failures import worst_boards
from seepp.evaluation.image_metrics import ColorVideoVdp, Lpips, mse, psnr, ssim
from seepp.evaluation.plan_scores import board_counts, final_percentages, planned_boards
from seepp.evaluation.tally import ReadingTally
from seepp.evaluation.records import HIGHER_IS_BETTER
from seepp.video.data import read_sequences
from seepp.video.imagine import imagine

FRAME_METRICS = ("mse", "psnr", "ssim", "lpips")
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
    """per video: metric -> [S] per-sample scores (a video's mean over its frames). The spread is the
    standard deviation over test videos of their mean over samples."""
    out = {"mean_over_samples": {}, "best_of_n": {}, "std_over_videos": {}}
    for name, higher in HIGHER_IS_BETTER.items():
        values = [v[name] for v in per_video if name in v and not np.isnan(v[name]).all()]
        if not values:
            out["mean_over_samples"][name] = out["best_of_n"][name] = out["std_over_videos"][name] = "n/a"
            continue
        best = [np.nanmax(v) if higher else np.nanmin(v) for v in values]
        out["mean_over_samples"][name] = round(float(np.mean([np.nanmean(v) for v in values])), 5)
        out["best_of_n"][name] = round(float(np.mean(best)), 5)
        out["std_over_videos"][name] = round(float(np.std([np.nanmean(v) for v in values])), 5)
    return out


READERS_HOW = (
    "final_board: the final imagined keyframe against the plan's final board (told no plan: its letters against the "
    "word's), every test item counted (a plan that did not parse or execute: its slots wrong); by_judge: the "
    "independent judge (models/judge: trained on fresh rendered scenes alone, no copied letter, no model output, "
    "no test or validation scene), the headline; by_ocr: the OCR, the loop's reader (trained with letters drawn as "
    "ecsm_copy draws them); readers_agree: slots the two read alike; ground_truth_final: each reader on the true "
    "final keyframes of the same test videos, its ceiling")

PER_VIDEO_HOW = ("per test video, along the headline plan: the final-board slots each reader read right (letter and "
                 "color; told no plan, the letter) over every sample, a failed plan's slots counted wrong: the unit "
                 "the report's paired bootstrap between models resamples")

# What the planner is given and how it decodes, for each way the pipeline is scored.
FEEDS = {
    "constrained_true_objects": ("grammar-constrained decoding, given the scene's true objects", True, False),
    "free_true_objects": ("free decoding (the language model alone), given the scene's true objects", False, False),
    "constrained_read_objects": ("grammar-constrained decoding, given the objects the OCR lists in the initial "
                                 "frame (as `seepp plan --image` does): the pipeline from pixels", True, True),
}
HEADLINE_FEED = "constrained_true_objects"


def read_samples(reader, videos: np.ndarray, keyframes: list[int]) -> list[list]:
    """videos [S, T, H, W, 3] -> per sample, the OCR's readings of its keyframes (one reader call)."""
    readings = reader.read(videos[:, keyframes].reshape(-1, *videos.shape[2:]))
    return [readings[s * len(keyframes):(s + 1) * len(keyframes)] for s in range(len(videos))]


def _tallies(predictor, judged: bool) -> dict[str, ReadingTally]:
    """One per feed; a model told no plan is scored on the headline alone."""
    return {name: ReadingTally(judged) for name in (FEEDS if predictor.needs_plan else (HEADLINE_FEED,))}


def _ceiling(reader, truth: np.ndarray, truth_plan) -> dict:
    """A reader on the true final keyframe, against the true final board: its ceiling on this video."""
    return board_counts(planned_boards(truth_plan)[-1], reader.read(truth[None])[0].board)


def _evaluate_video(predictor, reader, planner, video: dict, truth: np.ndarray, n_samples: int, sample_seed: int,
                    lpips: Lpips | None, vdp: ColorVideoVdp, keep_sample: bool, judge=None) -> dict:
    """One test video, truth [T, H, W, 3] -> its scores and its feeds' tallies (merged by `evaluate_model`)."""
    feeds, copy_tally = _tallies(predictor, judge is not None), ReadingTally(judge is not None)
    keyframes = [k * predictor.steps_per_action for k in range(N_KEYFRAMES)]
    truth_plan = [parse_action(text) for text in video["plan"]]
    ceiling = {"by_ocr": _ceiling(reader, truth[keyframes[-1]], truth_plan)}
    ceiling |= {"by_judge": _ceiling(judge, truth[keyframes[-1]], truth_plan)} if judge is not None else {}
    imagined = imagine(predictor, truth[0], video["task"], truth_plan, n_samples, sample_seed)
    # Same plan, same seed: the same frames. The feeds mostly write one plan (a valid free greedy plan is
    # the constrained one), so each distinct plan is imagined once.
    imagined_along = {tuple(truth_plan): imagined}
    read_along, judged_along = {}, {}  # the readers' readings of each plan's imagined keyframes: the feeds' plans mostly agree
    # a plan depends on the objects as a set (the prompt lists them sorted): a right OCR inventory plans as the truth
    plans_for = {}
    scores = frame_scores(imagined, truth, lpips)
    per_video = {**{name: values.mean(1) for name, values in scores.items()},
                 "cvvdp_jod": np.array([vdp(sample, truth) for sample in imagined])}
    copy = np.repeat(truth[None, :1], len(truth), axis=1)  # [1, T, H, W, 3]: the initial frame throughout
    copy_per_video = {**{name: values.mean(1) for name, values in frame_scores(copy, truth, lpips).items()},
                      "cvvdp_jod": np.array([vdp(copy[0], truth)])}
    headline_plan = None
    for name, tally in feeds.items():
        _, constrained, from_pixels = FEEDS[name]
        plan = None
        if predictor.needs_plan:
            objects = list(reader.read(truth[:1])[0].inventory) if from_pixels else video_objects(video)
            asked = (frozenset(objects), constrained)
            if asked not in plans_for:
                (plans_for[asked],) = planner.plan(video["word"], objects, constrained=constrained)
            plan = plans_for[asked]
            if plan is None:
                tally.fail(n_samples, unparsed=True)
                continue
            try:
                execute_plan(plan)
            except GrammarError:  # e.g. the same letter placed twice: there is no planned board to score
                tally.fail(n_samples, unparsed=False)
                continue
        headline_plan = plan if name == HEADLINE_FEED else headline_plan
        # a model told no plan imagines the same frames whatever the plan: reuse them
        if plan and tuple(plan) not in imagined_along:
            imagined_along[tuple(plan)] = imagine(predictor, truth[0], video["task"], plan, n_samples, sample_seed)
        key = tuple(plan) if plan else tuple(truth_plan)
        if key not in read_along:
            read_along[key] = read_samples(reader, imagined_along[key], keyframes)
            judged_along[key] = read_samples(judge, imagined_along[key], keyframes) if judge else None
        tally.add(read_along[key], plan, video["word"], judged_along[key])
    if headline_plan is not None or not predictor.needs_plan:
        copy_tally.add(read_samples(reader, copy, keyframes), headline_plan, video["word"],
                       read_samples(judge, copy, keyframes) if judge else None)
    final = _final_board(video, truth, keyframes[-1], headline_plan or (None if predictor.needs_plan else truth_plan),
                         imagined_along, judged_along if judge else read_along)
    sample = None
    if keep_sample:
        planned = [a.text for a in headline_plan] if headline_plan else None
        sample = {"video_id": video["video_id"], "task": video["task"], "truth": truth,
                  "imagined": imagined[0], "true_plan": video["plan"], "plan": planned}
    return {"scores": scores, "per_video": per_video, "copy_per_video": copy_per_video, "feeds": feeds,
            "copy_tally": copy_tally, "sample": sample, "ceiling": ceiling, "final": final}


def _final_board(video: dict, truth: np.ndarray, last: int, actions: list | None, imagined_along: dict,
                 read_along: dict) -> dict:
    """Sample 0's imagined final board (frame `last`) along the headline plan and its reading: the failure page's."""
    plan = tuple(actions) if actions else None
    final = {"truth": truth[last], "imagined": None, "read": None, "task": video["task"],
             "plan": [a.text for a in plan] if plan else None}
    if plan in read_along:
        final["imagined"], final["read"] = imagined_along[plan][0][last], read_along[plan][0][-1].to_json()
    return final


def evaluate_model(predictor, reader, planner, test_videos: list[dict], frames, n_samples: int, seed: int,
                   lpips: Lpips | None, advance=lambda n=1: None, workers: int = 1,
                   judge=None, worst: list | None = None) -> tuple[dict, list[dict], list[dict]]:
    """-> (metrics, per-keyframe curve rows, a few samples for GIFs); into `worst`, when given, the imagined
    final boards read worst (seepp.evaluation.failures). Test video i imagines from seed + i, so `workers`
    (seepp.core.workers) changes no score."""
    data = read_sequences(frames, test_videos, predictor.mode)
    vdp = ColorVideoVdp(frames_per_second=2 if predictor.mode == "keyframe" else 2 * predictor.steps_per_action)
    results = map_forked(lambda i: _evaluate_video(
        predictor, reader, planner, test_videos[i], data.frames[i].permute(0, 2, 3, 1).numpy(), n_samples, seed + i,
        lpips, vdp, keep_sample=i < 3, judge=judge), len(test_videos), workers, advance)
    per_frame = [r["scores"] for r in results]
    per_video = [r["per_video"] for r in results]
    copy_per_video = [r["copy_per_video"] for r in results]
    samples = [r["sample"] for r in results if r["sample"] is not None]
    feeds, copy_tally = _tallies(predictor, judge is not None), ReadingTally(judge is not None)
    for r in results:
        for name, tally in r["feeds"].items():
            feeds[name].merge(tally)
        copy_tally.merge(r["copy_tally"])
    headline = feeds[HEADLINE_FEED]
    curve = [{"keyframe": k + 1, **{key: None for key in ("letter", "color", "both")}} for k in range(N_SLOTS)]
    if headline.counts:
        curve = [{key: row[key] for key in ("keyframe", "letter", "color", "both")} for row in headline.curve()]
    if headline.judge_counts:  # the judge's beside the OCR's
        curve = [row | {f"judge_{key}": judged[key] for key in ("letter", "color", "both")}
                 for row, judged in zip(curve, headline.curve(headline.judge_counts))]
    image = summarize(per_video)
    image["per_frame"] = per_frame_means(per_frame)
    image["how"] = HOW
    told = predictor.needs_plan
    plan_how = ("the OCR reads each imagined keyframe (planner's plan, all samples); percent of the slots the "
                "plan has filled by that keyframe whose letter / color / both are the planned ones")
    ocr_vs_plan = headline.scores(plan_how if told else "n/a: this model is told no plan")
    final = ocr_vs_plan.pop("final_frame_letter")
    metrics = {
        "test_videos": len(test_videos), "samples": n_samples, "mode": predictor.mode,
        "image_vs_truth": image,
        "ocr_vs_plan": {**ocr_vs_plan, "planner_feed": FEEDS[HEADLINE_FEED][0] if told else "n/a"},
        "final_frame_letter": {
            "how": "percent of the final imagined frame's 4 board slots that hold the task word's letter (OCR)",
            **final,
        },
        "pipelines": {name: {**tally.scores(plan_how), "planner_feed": FEEDS[name][0]}
                      for name, tally in feeds.items() if name != HEADLINE_FEED},
        "copy_initial": {
            "how": "the initial frame copied as every predicted frame: the do-nothing baseline, scored as the model "
                   "is (image metrics against the ground truth; the OCR's reading against the headline plan)",
            "image_vs_truth": {k: v for k, v in summarize(copy_per_video).items() if k != "best_of_n"},
            **copy_tally.scores(plan_how if told else "n/a: this model is told no plan"),
        },
        "readers": _readers(results, judge is not None),
        "per_video": [{"video_id": video["video_id"], **r["feeds"][HEADLINE_FEED].per_video()}
                      for video, r in zip(test_videos, results)],
    }
    if worst is not None:
        worst.extend(_worst(test_videos, results, metrics["per_video"], "judge" if judge is not None else "ocr"))
    return metrics, curve, samples


def _worst(test_videos: list[dict], results: list[dict], per_video: list[dict], reader: str) -> list[dict]:
    finals = [{"video_id": video["video_id"], "word": video["word"], **r["final"], **row.get(reader, {"hits": 0, "slots": 0})}
              for video, r, row in zip(test_videos, results, per_video)]
    return worst_boards(finals)


def _readers(results: list[dict], judged: bool) -> dict:
    """What each reader reads on the true final keyframes of the same test videos: its ceiling."""
    readers = ("by_ocr", "by_judge") if judged else ("by_ocr",)
    return {"how": READERS_HOW, "ground_truth_final": {
        name: final_percentages([r["ceiling"][name] for r in results]) for name in readers}}
