"""Evaluation: imagined frames against the ground truth and against the plan (the paper's Tables I and II).

The evaluate stage's paths live here, free of torch, so the CLI can name them cheaply.
"""

from pathlib import Path

VIDEO_METRICS = Path("metrics/video.json")
KEYFRAME_PLOT = Path("metrics/video_keyframes.json")
SHOWCASE_DIR = Path("reports/showcase")  # every run imagines the same few test videos (seepp.evaluate.showcase)
TABLES = Path("metrics/tables.md")
FIGURES_DIR = Path("reports")
KEYFRAME_FIGURE = "fig5_keyframe_accuracy.png"
QUALITATIVE_FIGURE = "fig3_qualitative.png"
SEEN_UNSEEN_FIGURE = "fig4_seen_unseen.png"
GALLERY = "gallery.html"
GALLERY_IMAGES = "gallery"  # beside the page: the showcase PNGs of runs that are only in git (gitignored)
