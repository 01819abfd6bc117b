"""The base layer: the instruction grammar, the palette, paths, params, registries, errors,
files, progress and tracking. No torch, no pybullet."""
