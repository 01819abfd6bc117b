"""What a training step feeds a video model besides the frames: each video's per-step phrase vectors,
and ecsm_copy's supervision (the simulator's geometry, font letters pasted on the table)."""

from __future__ import annotations

from dataclasses import replace

import torch

from seepp.core.params import VideoParams
from seepp.video.conditioning import Conditioner
from seepp.video.data import Sequences
from seepp.video.model import VideoConfig


def model_config(params: VideoParams, conditioner: Conditioner) -> VideoConfig:
    """The network's shape: the params' sizes, and what the conditioner feeds it."""
    language = conditioner.dim > 0
    copy = params.model == "ecsm_copy"
    return VideoConfig(
        kind=params.model, g_dim=params.g_dim, z_dim=params.z_dim, rnn_size=params.rnn_size,
        predictor_layers=params.predictor_layers, prior_layers=params.prior_layers,
        nf=params.copy.width if copy else params.nf, beta=params.beta, vector_dim=conditioner.dim,
        n_slots=(conditioner.dim if params.model == "csm" else params.n_slots) if language else 0,
        slot_dim=params.slot_dim if language else 0, concept_dim=params.concept_dim if language else 0,
        locate_weight=params.copy.locate_weight if copy else 0.0,
        hidden_letters=params.copy.hidden_letters if copy else (), prior_fonts=params.copy.prior_fonts if copy else "all")


class StepVectors:
    """Each video's per-step constituent vectors as indices into one table of distinct rows,
    so the encoder runs once per distinct text, never per training step."""

    def __init__(self, conditioner: Conditioner, data: Sequences):
        self.table = None
        if conditioner.encoder is None:
            return
        rows = [conditioner.texts(task, labels) for task, labels in zip(data.tasks, data.labels)]
        distinct = sorted({row for video in rows for row in video})
        where = {row: i for i, row in enumerate(distinct)}
        self.table = conditioner.vectors(distinct)  # [U, roles, dim]
        self.index = torch.tensor([[where[row] for row in video] for video in rows])

    def __call__(self, videos: torch.Tensor) -> torch.Tensor | None:
        return None if self.table is None else self.table[self.index[videos]]


class CopySupervision:
    """ecsm_copy's extra inputs at each training step: the simulator's geometry of the batch's
    keyframes, with font-rendered letters pasted on the table (drawn from the seed and the
    step alone, so a resumed run pastes the same ones), and every object's phrase vector."""

    def __init__(self, params: VideoParams, data: Sequences, conditioner: Conditioner):
        from seepp.video.glyph_prior import PRIOR_FONTS, GlyphPaster

        self.seed = params.seed if params.train_seed is None else params.train_seed  # the training's draw
        self.pasted = params.copy.pasted_letters
        self.state = data.scene_state()
        self.object_vectors = conditioner.object_vectors()
        fonts, hidden = PRIOR_FONTS[params.copy.prior_fonts], params.copy.hidden_letters
        self.paster = GlyphPaster(data.frames.shape[-1], fonts, hidden) if self.pasted else None

    def __call__(self, frames: torch.Tensor, videos: torch.Tensor, step: int) -> tuple[torch.Tensor, dict]:
        state = self.state[videos]
        if self.paster is not None:
            generator = torch.Generator().manual_seed(self.seed * 1_000_003 + step)
            pasted, objects = self.paster.paste(frames.cpu(), state.objects, state.slots, self.pasted, generator)
            frames, state = pasted.to(frames.device), replace(state, objects=objects)
        return frames, {"state": state, "object_vectors": self.object_vectors}
