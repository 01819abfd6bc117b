"""The registries every layer names: video models, frame modes, text encoders.

Torch-free, so params can be checked before anything heavy is imported. A new model is a
new entry here and a branch in `seepp.video.model.build_model`.
"""

# model -> (where each step's constituent vectors come from, what the constituents are)
MODELS = {
    "svg_lp": (None, None),  # no language
    "csm": ("onehot", "instruction"),  # CSM's concept dictionary
    "ecsm": ("text_encoder", "instruction"),  # See-PP: frozen text embeddings, soft gates
    "ecsm_noplan": ("text_encoder", "task"),  # ECSM given the task text at every step
    "ecsm_copy": ("text_encoder", "instruction"),  # beyond the paper: finds the letter, moves its pixels
}
KEYFRAME_ONLY = ("ecsm_copy",)  # a keyframe step is one rigid move of one letter; dense frames show the arm
MODES = ("keyframe", "dense")
SPLITS = ("random", "unseen")
ENCODERS = ("clip", "minilm", "onehot")
