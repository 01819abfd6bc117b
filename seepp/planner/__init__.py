"""The GPT-2 planner: its corpus, its training, and grammar-constrained decoding."""
