"""The pipeline's fixed paths, relative to the repository root: dvc.yaml names the same ones.

Here, free of torch, so the CLI can name them before any heavy import.
"""

from pathlib import Path

PARAMS_FILE = Path("params.yaml")
PARAMS_CHECKED = Path("data/params.checked")  # the params stage's output, which every stage depends on
PROFILES_DIR = Path("profiles")

# render, manifest
RAW_DIR = Path("data/raw")
MANIFEST_DIR = Path("data/manifests")
DATA_METRICS = Path("metrics/data.json")
SIDES_DIR = Path("data/sides")  # sides: fresh validation, judge and reader scenes (seepp.data.sides)

# planner_train, planner_eval
PLANNER_DIR = Path("models/planner")
PLANNER_TRAIN_METRICS = Path("metrics/planner_train.json")
PLANNER_METRICS = Path("metrics/planner.json")

# ocr
OCR_DIR = Path("models/ocr")
OCR_METRICS = Path("metrics/ocr.json")
OCR_BLUR_PLOT = Path("metrics/ocr_blur.json")

# judge
JUDGE_DIR = Path("models/judge")
JUDGE_METRICS = Path("metrics/judge.json")

# text_encoder
TEXT_ENCODER_DIR = Path("models/text_encoder")
TEXT_ENCODER_METRICS = Path("metrics/text_encoder.json")
SPEC_FILE = "encoder.json"  # which encoder the stage settled on, and its weights

# train
VIDEO_DIR = Path("models/video")
VIDEO_CHECKPOINT = "video.pt"
TRAIN_METRICS = Path("metrics/train.json")
TRAIN_LOSS_PLOT = Path("metrics/train_loss.json")
RESUME_DIR = Path("checkpoints/video")  # outside DVC's outs, which it empties before a run

# every trained model's per-step curve, for dvc plots (what each stage logged to MLflow at each step)
CURVES_DIR = Path("metrics/curves")


def curve_file(stage: str) -> Path:
    return CURVES_DIR / f"{stage}.json"


# evaluate
VIDEO_METRICS = Path("metrics/video.json")
VIDEO_PER_VIDEO = Path("metrics/video_per_video.json")  # each test video's final-board reading: paired comparisons
KEYFRAME_PLOT = Path("metrics/video_keyframes.json")
SHOWCASE_DIR = Path("reports/showcase")  # every run imagines the same few test videos (seepp.evaluation.showcase)
WORST_BOARDS_DIR = Path("reports/worst_boards")  # the imagined final boards the judge reads worst (seepp.evaluation.failures)

# spell
SPELL_METRICS = Path("metrics/spell.json")
LOST_SCENES_DIR = Path("reports/lost_scenes")  # the test scenes the loop did not spell, pictured

# report
TABLES = Path("metrics/tables.md")
FIGURES_DIR = Path("reports")
KEYFRAME_FIGURE = "fig5_keyframe_accuracy.png"
QUALITATIVE_FIGURE = "fig3_qualitative.png"
SEEN_UNSEEN_FIGURE = "fig4_seen_unseen.png"
GALLERY = "gallery.html"
FAILURES_PAGE = "failures.html"  # the lost loop scenes and the worst imagined boards (seepp.report.failures)
GALLERY_IMAGES = "gallery"  # beside the page: the showcase PNGs of runs that are only in git (gitignored)
RUNS_DIR = Path("reports/runs")  # runs `seepp ablate` saved, one folder each
