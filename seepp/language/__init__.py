"""Language: the instruction grammar, the planner, and the text encoders.

The text_encoder stage's paths live here, free of torch, so the CLI can name them cheaply.
"""

from pathlib import Path

TEXT_ENCODER_DIR = Path("models/text_encoder")
TEXT_ENCODER_METRICS = Path("metrics/text_encoder.json")
SPEC_FILE = "encoder.json"  # which encoder the stage settled on, and its weights
