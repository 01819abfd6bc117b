"""Language-conditioned video prediction: the paper's four models on SVG-LP's backbone, and ecsm_copy.

Which models exist, and what conditions each, is `seepp.core.registry.MODELS`.
"""
