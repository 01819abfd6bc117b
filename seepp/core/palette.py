"""The scene's colors: the letters' six, the table, the board and its slot lines (RGB(A) in 0..1).

The simulator paints with them; the glyph CLIP and the copy model's pasted letters draw with
the same values, so they live below both.
"""

RGB = {
    "red": (0.90, 0.10, 0.10),
    "green": (0.10, 0.72, 0.20),
    "blue": (0.15, 0.30, 0.95),
    "yellow": (0.98, 0.85, 0.10),
    "purple": (0.60, 0.20, 0.80),
    "orange": (1.00, 0.50, 0.05),
}
TABLE_RGBA = (0.82, 0.71, 0.55, 1.0)
BOARD_RGBA = (0.20, 0.22, 0.25, 1.0)
SLOT_LINE_RGBA = (0.55, 0.57, 0.60, 1.0)
