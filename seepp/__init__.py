"""See-PP: language-guided cognitive planning with video prediction."""

__version__ = "0.1.0"
