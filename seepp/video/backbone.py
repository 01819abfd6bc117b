"""SVG-LP's frame encoder and decoder (Denton & Fergus 2018, `dcgan_64`).

The encoder maps a 64x64 frame to a g_dim vector through four stride-2 convolutions; the
decoder mirrors it and takes the encoder's activations of a context frame as skip
connections, so it only has to draw what changed. Widths scale with `nf` (SVG-LP: 64).
"""

from __future__ import annotations

import torch
from torch import nn


def _down(c_in: int, c_out: int, norm: bool = True) -> nn.Sequential:
    layers = [nn.Conv2d(c_in, c_out, 4, 2, 1)]
    if norm:
        layers.append(nn.BatchNorm2d(c_out))
    return nn.Sequential(*layers, nn.LeakyReLU(0.2, inplace=True))


def _up(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(nn.ConvTranspose2d(c_in, c_out, 4, 2, 1), nn.BatchNorm2d(c_out),
                         nn.LeakyReLU(0.2, inplace=True))


class Encoder(nn.Module):
    """[B, 3, 64, 64] in [0, 1] -> ([B, g_dim], skips at 32, 16, 8 and 4 px)."""

    def __init__(self, g_dim: int, nf: int):
        super().__init__()
        self.blocks = nn.ModuleList([_down(3, nf, norm=False), _down(nf, nf * 2), _down(nf * 2, nf * 4),
                                     _down(nf * 4, nf * 8)])
        self.out = nn.Sequential(nn.Conv2d(nf * 8, g_dim, 4, 1, 0), nn.BatchNorm2d(g_dim), nn.Tanh())

    def forward(self, frame: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
        skips, x = [], frame
        for block in self.blocks:
            x = block(x)
            skips.append(x)
        return self.out(x).flatten(1), skips


class Decoder(nn.Module):
    """([B, g_dim], the context frame's skips) -> [B, 3, 64, 64] in [0, 1]."""

    def __init__(self, g_dim: int, nf: int):
        super().__init__()
        self.inp = nn.Sequential(nn.ConvTranspose2d(g_dim, nf * 8, 4, 1, 0), nn.BatchNorm2d(nf * 8),
                                 nn.LeakyReLU(0.2, inplace=True))
        self.blocks = nn.ModuleList([_up(nf * 8 * 2, nf * 4), _up(nf * 4 * 2, nf * 2), _up(nf * 2 * 2, nf)])
        self.out = nn.Sequential(nn.ConvTranspose2d(nf * 2, 3, 4, 2, 1), nn.Sigmoid())

    def forward(self, vector: torch.Tensor, skips: list[torch.Tensor]) -> torch.Tensor:
        x = self.inp(vector[:, :, None, None])
        for block, skip in zip(self.blocks, reversed(skips[1:])):
            x = block(torch.cat([x, skip], 1))
        return self.out(torch.cat([x, skips[0]], 1))
