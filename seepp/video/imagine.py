"""Imagining a task: the trained video model rolled out from an initial frame along a plan.

One function, `imagine`, used by the evaluation and by `seepp imagine`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from seepp.core.errors import SeeppError
from seepp.core.grammar import WORD_LENGTH, Action, CSMLabel
from seepp.core.paths import VIDEO_CHECKPOINT, VIDEO_DIR
from seepp.core.registry import MODELS
from seepp.nn import training
from seepp.video.conditioning import Conditioner
from seepp.video.data import to_float, to_uint8
from seepp.video.model import VideoConfig, build_model


class VideoPredictor:
    """A trained video model and its conditioner, loaded from models/video."""

    def __init__(self, model_dir: Path = VIDEO_DIR, expected: str | None = None):
        """With `expected` (the params' `model`), a folder holding another kind of model is refused."""
        path = Path(model_dir) / VIDEO_CHECKPOINT
        if not path.is_file():
            raise SeeppError(f"no video model at {path}: train one with `dvc repro train`")
        fix = "retrain it with `dvc repro train`"
        state = training.load_checkpoint(path, fix, ("config", "conditioner", "mode", "steps_per_action", "state_dict"))
        try:
            self.config = VideoConfig(**state["config"])
            self.model = build_model(self.config)
        except (TypeError, ValueError, KeyError) as error:
            raise SeeppError(f"{path} holds an unknown video config ({error}): {fix}") from None
        try:
            self.conditioner = Conditioner.from_spec(state["conditioner"])
        except (KeyError, TypeError, AttributeError) as error:
            raise SeeppError(f"{path} holds an unknown conditioner ({type(error).__name__}: {error}): {fix}") from None
        if expected is not None and self.config.kind != expected:
            raise SeeppError(f"{model_dir} holds a {self.config.kind} model but params say model={expected}: "
                             "run `dvc repro train`")
        self.mode, self.steps_per_action = state["mode"], state["steps_per_action"]
        self.device = training.device()
        training.load_weights(self.model, state["state_dict"], path, fix)
        self.model.to(self.device).eval()

    @property
    def kind(self) -> str:
        return self.config.kind

    @property
    def needs_plan(self) -> bool:
        return MODELS[self.kind][1] == "instruction"


def rollout(model: torch.nn.Module, first: torch.Tensor, vectors: torch.Tensor | None,
            labels: list[list[CSMLabel | None]], generator: torch.Generator) -> torch.Tensor:
    """first [B, 3, 64, 64] -> [B, steps + 1, 3, 64, 64] along each video's step labels;
    ecsm_copy's finders are also told which letter and color each step names."""
    steps = len(labels[0])
    if model.config.kind != "ecsm_copy":
        return model.generate(first, vectors, steps, generator)
    from seepp.video.scene_state import glyph_ids

    glyphs = torch.stack([glyph_ids(video) for video in labels]).to(first.device)
    return model.generate(first, vectors, steps, generator, glyphs=glyphs)


def imagine(predictor: VideoPredictor, initial_frame: np.ndarray, task: str, plan: list[Action] | None,
            n_samples: int = 1, seed: int = 0) -> np.ndarray:
    """initial_frame [64, 64, 3] uint8 -> [n_samples, steps + 1, 64, 64, 3] uint8.

    Models told the instructions need the plan; the others ignore it and take the same
    number of steps (one per action in keyframe mode, the dataset's frames per action in
    dense mode). z comes from the learned prior; each predicted frame is fed back."""
    if n_samples < 1:
        raise SeeppError(f"n_samples must be at least 1, got {n_samples}")
    return imagine_plans(predictor, initial_frame, task, [plan] * n_samples, seed)


def imagine_plans(predictor: VideoPredictor, initial_frame: np.ndarray, task: str,
                  plans: list[list[Action] | None], seed: int = 0) -> np.ndarray:
    """One sample along each plan, all from the same initial frame, in one batch ->
    [len(plans), steps + 1, 64, 64, 3] uint8 (see `imagine`; the plans must have as many steps)."""
    if predictor.needs_plan and not all(plans):
        raise SeeppError(f"{predictor.kind} imagines along a plan: give it one")
    labels = [[action.csm for action in plan for _ in range(predictor.steps_per_action)] if plan else
              [None] * (WORD_LENGTH * predictor.steps_per_action) for plan in plans]
    if len({len(video) for video in labels}) != 1:
        raise SeeppError("plans imagined together must have as many steps")
    conditioner, device = predictor.conditioner, predictor.device
    vectors = torch.stack([conditioner.vectors(conditioner.texts(task, video)) for video in labels]).to(device) \
        if conditioner.encoder is not None else None
    first = to_float(torch.from_numpy(np.ascontiguousarray(initial_frame)).permute(2, 0, 1)[None]).to(device)
    first = first.expand(len(plans), -1, -1, -1)
    generator = torch.Generator(device=device).manual_seed(seed)
    return to_uint8(rollout(predictor.model, first, vectors, labels, generator))
