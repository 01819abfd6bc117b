"""Experiments over the pipeline: profiles, the ablation grid, benchmarks and CI's gate."""
