"""The OCR: reads the board (letter and color per slot) and the scene's inventory from a frame.

The pipeline's OCR paths live here, free of torch, so the CLI can name them cheaply.
"""

from pathlib import Path

OCR_DIR = Path("models/ocr")
OCR_METRICS = Path("metrics/ocr.json")
OCR_BLUR_PLOT = Path("metrics/ocr_blur.json")
