"""The OCR: reads the board (letter and color per slot) and the scene's inventory from a frame."""
