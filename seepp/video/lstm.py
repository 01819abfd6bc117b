"""SVG-LP's recurrent parts: the frame predictor and the Gaussian prior and posterior over z."""

from __future__ import annotations

import torch
from torch import nn


class _Stack(nn.Module):
    """Linear embedding, a stack of LSTM cells, state carried between calls (reset per video)."""

    def __init__(self, in_dim: int, hidden: int, layers: int):
        super().__init__()
        self.embed = nn.Linear(in_dim, hidden)
        self.cells = nn.ModuleList([nn.LSTMCell(hidden, hidden) for _ in range(layers)])
        self.hidden = hidden
        self.state: list[tuple[torch.Tensor, torch.Tensor]] = []

    def reset(self, batch: int, device: torch.device) -> None:
        zeros = torch.zeros(batch, self.hidden, device=device)
        self.state = [(zeros, zeros) for _ in self.cells]

    def step(self, x: torch.Tensor) -> torch.Tensor:
        h = self.embed(x)
        for i, cell in enumerate(self.cells):
            self.state[i] = cell(h, self.state[i])
            h = self.state[i][0]
        return h


class Predictor(_Stack):
    """The next frame's g_dim vector from the predictor's input (SVG-LP: 2 layers, tanh out)."""

    def __init__(self, in_dim: int, out_dim: int, hidden: int, layers: int):
        super().__init__(in_dim, hidden, layers)
        self.out = nn.Sequential(nn.Linear(hidden, out_dim), nn.Tanh())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out(self.step(x))


class GaussianLSTM(_Stack):
    """A diagonal Gaussian over z and a reparameterized sample of it (SVG-LP: 1 layer)."""

    def __init__(self, in_dim: int, z_dim: int, hidden: int, layers: int):
        super().__init__(in_dim, hidden, layers)
        self.mu = nn.Linear(hidden, z_dim)
        self.logvar = nn.Linear(hidden, z_dim)

    def forward(self, x: torch.Tensor, generator: torch.Generator | None = None):
        h = self.step(x)
        mu, logvar = self.mu(h), self.logvar(h)
        noise = torch.randn(mu.shape, generator=generator, device=mu.device, dtype=mu.dtype)
        return mu + noise * torch.exp(0.5 * logvar), mu, logvar


def kl_divergence(mu_q, logvar_q, mu_p, logvar_p) -> torch.Tensor:
    """KL(q || p) of diagonal Gaussians, summed over z, averaged over the batch (SVG-LP's kl_criterion)."""
    kl = 0.5 * (logvar_p - logvar_q + (logvar_q.exp() + (mu_q - mu_p) ** 2) / logvar_p.exp() - 1)
    return kl.sum(1).mean()
