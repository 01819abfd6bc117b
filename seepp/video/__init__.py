"""Language-conditioned video prediction: the paper's four models on SVG-LP's backbone, and ecsm_copy.

The registry of `model` values lives here (torch-free, so params can be checked cheaply):
what conditions each model's predictor. New models are new entries.
"""

from pathlib import Path

VIDEO_DIR = Path("models/video")
CHECKPOINT = "video.pt"
TRAIN_METRICS = Path("metrics/train.json")
TRAIN_LOSS_PLOT = Path("metrics/train_loss.json")
RESUME_DIR = Path("checkpoints/video")  # outside DVC's outs, which it empties before a run

# model -> (where each step's constituent vectors come from, what the constituents are)
MODELS = {
    "svg_lp": (None, None),  # no language
    "csm": ("onehot", "instruction"),  # CSM's concept dictionary
    "ecsm": ("text_encoder", "instruction"),  # See-PP: frozen text embeddings, soft gates
    "ecsm_noplan": ("text_encoder", "task"),  # ECSM given the task text at every step
    "ecsm_copy": ("text_encoder", "instruction"),  # beyond the paper: finds the letter, moves its pixels
}
KEYFRAME_ONLY = ("ecsm_copy",)  # a keyframe step is one rigid move of one letter; dense frames show the arm
MODES = ("keyframe", "dense")
