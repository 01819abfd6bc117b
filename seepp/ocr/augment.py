"""Image degradations: Gaussian blur (training augmentation and the blur evaluation) and
the rest of the training augmentation (noise, brightness)."""

from __future__ import annotations

import math

import torch
from torch.nn import functional as F


def gaussian_blur(images: torch.Tensor, sigma) -> torch.Tensor:
    """images [B, C, H, W]; sigma in pixels, one for all or one per image ([B]); 0: unchanged.
    Separable kernel of radius ceil(3 sigma), reflected borders."""
    batch, channels, height, width = images.shape
    sigma = torch.as_tensor(sigma, dtype=images.dtype).expand(batch)
    radius = max(1, math.ceil(3 * float(sigma.max())))
    offsets = torch.arange(-radius, radius + 1, dtype=images.dtype)
    safe = sigma.clamp(min=1e-3)[:, None]
    kernels = torch.exp(-0.5 * (offsets[None, :] / safe) ** 2)
    kernels = torch.where(sigma[:, None] > 0, kernels, (offsets == 0).to(images.dtype)[None, :])
    kernels = (kernels / kernels.sum(1, keepdim=True)).repeat_interleave(channels, 0)  # [B*C, k]
    x = F.pad(images.reshape(1, batch * channels, height, width), (radius,) * 4, mode="reflect")
    x = F.conv2d(x, kernels[:, None, None, :], groups=batch * channels)
    x = F.conv2d(x, kernels[:, None, :, None], groups=batch * channels)
    return x.reshape(batch, channels, height, width)


def augment(images: torch.Tensor, generator: torch.Generator, blur_max: float, noise_max: float) -> torch.Tensor:
    """Random per-image blur (half the images, sigma up to blur_max), brightness x0.9-1.1
    and Gaussian noise (std up to noise_max): ways an imagined frame differs from a
    rendered one, short of moving or changing its content. (No shifts: the board reader
    learns where the slots are, and the board's own pose varies from scene to scene.)"""
    batch = images.shape[0]

    def uniform(low, high, *shape):
        return low + (high - low) * torch.rand(*shape, generator=generator)

    sigma = uniform(0, blur_max, batch) * (torch.rand(batch, generator=generator) < 0.5)
    images = gaussian_blur(images, sigma) * uniform(0.9, 1.1, batch, 1, 1, 1)
    images = images + torch.randn(images.shape, generator=generator) * uniform(0, noise_max, batch, 1, 1, 1)
    return images.clamp_(0, 1)
