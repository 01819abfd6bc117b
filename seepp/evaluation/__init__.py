"""Evaluation of the trained models: the planner in the simulator, the video models against the truth and the plan."""
