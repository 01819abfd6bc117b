"""One video model: SVG-LP (Denton & Fergus 2018) with an optional concept slot module.

Step t (frames 1..T-1), as in the paper's o_t = D(P(C'(E(o_{t-1} | L_t) | h_{t-1}))):
    h_{t-1}, skips = E(o_{t-1})                    skips: from the first frame only (SVG-LP)
    c_t  = C'(h_{t-1}, constituent vectors of L_t)  absent for svg_lp
    z_t ~ q(z | E(o_t)) in training, p(z | h_{t-1}, c_t) when imagining
    o_t  = D(P(h_{t-1}, c_t, z_t), skips)
loss = mean_t MSE(o_t) + beta * mean_t KL(q || p). The prior sees the instruction too, so
what it samples is about the action asked for.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F

from seepp.video.backbone import Decoder, Encoder
from seepp.video.concepts import ConceptSlots
from seepp.video.lstm import GaussianLSTM, Predictor, kl_divergence


@dataclass(frozen=True)
class VideoConfig:
    kind: str  # a key of seepp.core.registry.MODELS
    g_dim: int
    z_dim: int
    rnn_size: int
    predictor_layers: int
    prior_layers: int
    nf: int  # the first convolution width: video.nf (SVG-LP: 64), or video.copy.width for ecsm_copy
    beta: float
    vector_dim: int = 0  # a constituent vector's size (0: no language)
    n_slots: int = 0
    slot_dim: int = 0
    concept_dim: int = 0
    locate_weight: float = 0.0  # ecsm_copy: its finders' losses beside the pixel loss
    hidden_letters: tuple[str, ...] = ()  # ecsm_copy: letters its glyph prior and angle templates never show
    prior_fonts: str = "all"  # ecsm_copy: a key of seepp.video.glyph_prior.PRIOR_FONTS

    def to_dict(self) -> dict:
        return asdict(self)


class VideoModel(nn.Module):
    def __init__(self, config: VideoConfig):
        super().__init__()
        self.config = config
        c = config
        self.encoder, self.decoder = Encoder(c.g_dim, c.nf), Decoder(c.g_dim, c.nf)
        self.concepts = (ConceptSlots(c.g_dim, c.vector_dim, c.n_slots, c.slot_dim, c.concept_dim,
                                      soft_gates=c.kind != "csm") if c.vector_dim else None)
        concept_dim = self.concepts.out_dim if self.concepts else 0
        self.predictor = Predictor(c.g_dim + concept_dim + c.z_dim, c.g_dim, c.rnn_size, c.predictor_layers)
        self.prior = GaussianLSTM(c.g_dim + concept_dim, c.z_dim, c.rnn_size, c.prior_layers)
        self.posterior = GaussianLSTM(c.g_dim, c.z_dim, c.rnn_size, c.prior_layers)

    def _reset(self, batch: int, device: torch.device) -> None:
        for part in (self.predictor, self.prior, self.posterior):
            part.reset(batch, device)

    def _condition(self, h: torch.Tensor, vectors: torch.Tensor | None, t: int) -> torch.Tensor:
        if self.concepts is None:
            return h
        return torch.cat([h, self.concepts(h, vectors[:, t])], 1)

    def forward(self, frames: torch.Tensor, vectors: torch.Tensor | None = None,
                generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
        """frames [B, T, 3, 64, 64] in [0, 1]; vectors [B, T-1, roles, vector_dim] (step t-1 leads
        to frame t). Teacher-forced: each step starts from the true previous frame."""
        batch, steps = frames.shape[0], frames.shape[1] - 1
        encoded, skips = self.encoder(frames.flatten(0, 1))
        encoded = encoded.view(batch, steps + 1, -1)
        skips = [s.view(batch, steps + 1, *s.shape[1:])[:, 0] for s in skips]
        self._reset(batch, frames.device)
        mse, kl, predicted = 0.0, 0.0, []
        for t in range(steps):
            conditioned = self._condition(encoded[:, t], vectors, t)
            z, mu_q, logvar_q = self.posterior(encoded[:, t + 1], generator)
            _, mu_p, logvar_p = self.prior(conditioned, generator)
            frame = self.decoder(self.predictor(torch.cat([conditioned, z], 1)), skips)
            mse = mse + F.mse_loss(frame, frames[:, t + 1])
            kl = kl + kl_divergence(mu_q, logvar_q, mu_p, logvar_p)
            predicted.append(frame)
        mse, kl = mse / steps, kl / steps
        return {"loss": mse + self.config.beta * kl, "mse": mse, "kl": kl, "frames": torch.stack(predicted, 1)}

    @torch.no_grad()
    def generate(self, first: torch.Tensor, vectors: torch.Tensor | None, steps: int,
                 generator: torch.Generator | None = None) -> torch.Tensor:
        """first [B, 3, 64, 64] -> [B, steps + 1, 3, 64, 64]: z from the learned prior, each
        predicted frame encoded as the next step's input."""
        h, skips = self.encoder(first)
        self._reset(first.shape[0], first.device)
        frames = [first]
        for t in range(steps):
            conditioned = self._condition(h, vectors, t)
            z, _, _ = self.prior(conditioned, generator)
            frames.append(self.decoder(self.predictor(torch.cat([conditioned, z], 1)), skips))
            h, _ = self.encoder(frames[-1])
        return torch.stack(frames, 1)


def build_model(config: VideoConfig) -> nn.Module:
    """The model a config describes: ecsm_copy's own, or SVG-LP's backbone for the paper's four."""
    if config.kind == "ecsm_copy":
        from seepp.video.copy_model import CopyModel

        return CopyModel(config)
    return VideoModel(config)


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())

