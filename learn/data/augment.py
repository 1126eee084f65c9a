"""Augmentations in plain torch, applied to whole training batches.

Images (uint8, (N, ..., 3, H, W)): random shift (pad by replication, crop back; robomimic's), colour jitter (brightness,
contrast, saturation per image) and random erasing (a rectangle of noise; the seed's
settings: p = 0.5, scale (0.02, 0.05), ratio (0.5, 1.5)). Each image of a batch draws its
own parameters; all frames of one sample's history share them, so motion is not faked.

Low-dim observations (normalised): Gaussian noise of ``obs_noise`` standard deviations, off by
default. A policy trained on the experts' exact states meets states slightly off them as
soon as it acts; the noise teaches it to act the same around each recorded state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class AugmentConfig:
    shift: int = 4  # pixels of padding for the random shift (0: off)
    jitter: float = 0.3  # brightness / contrast / saturation factor range (1 ± jitter; 0: off)
    erase_p: float = 0.5
    erase_scale: tuple[float, float] = (0.02, 0.05)
    erase_ratio: tuple[float, float] = (0.5, 1.5)
    obs_noise: float = 0.0  # std of the noise added to normalised low-dim observations (0: off)


def _per_sample(images: torch.Tensor) -> tuple[torch.Tensor, tuple[int, ...]]:
    """(N, T, 3, H, W) or (N, 3, H, W) as (N, T, 3, H, W) floats, and the original shape."""
    shape = images.shape
    return (images.float() if images.dim() == 5 else images.float()[:, None]), tuple(shape)


def random_shift(x: torch.Tensor, pad: int, generator: torch.Generator | None = None) -> torch.Tensor:
    n, t, c, h, w = x.shape
    padded = torch.nn.functional.pad(x.reshape(n * t, c, h, w), (pad,) * 4, mode="replicate").reshape(
        n, t, c, h + 2 * pad, w + 2 * pad
    )
    dx = torch.randint(0, 2 * pad + 1, (n,), generator=generator)
    dy = torch.randint(0, 2 * pad + 1, (n,), generator=generator)
    return torch.stack([padded[i, :, :, dy[i] : dy[i] + h, dx[i] : dx[i] + w] for i in range(n)])


def colour_jitter(x: torch.Tensor, amount: float, generator: torch.Generator | None = None) -> torch.Tensor:
    n = x.shape[0]

    def factor() -> torch.Tensor:
        return (1 + (torch.rand(n, generator=generator) * 2 - 1) * amount).view(n, 1, 1, 1, 1)

    x = x * factor()  # brightness
    mean = x.mean(dim=(2, 3, 4), keepdim=True)
    x = (x - mean) * factor() + mean  # contrast
    grey = 0.299 * x[:, :, 0:1] + 0.587 * x[:, :, 1:2] + 0.114 * x[:, :, 2:3]
    return (x - grey) * factor() + grey  # saturation


def random_erase(x: torch.Tensor, config: AugmentConfig, generator: torch.Generator | None = None) -> torch.Tensor:
    n, _, c, h, w = x.shape
    x = x.clone()
    for i in range(n):
        if torch.rand(1, generator=generator).item() >= config.erase_p:
            continue
        area = (
            h
            * w
            * (
                config.erase_scale[0]
                + torch.rand(1, generator=generator).item() * (config.erase_scale[1] - config.erase_scale[0])
            )
        )
        log_lo, log_hi = math.log(config.erase_ratio[0]), math.log(config.erase_ratio[1])
        ratio = math.exp(log_lo + torch.rand(1, generator=generator).item() * (log_hi - log_lo))
        eh, ew = min(h, max(1, round(math.sqrt(area * ratio)))), min(w, max(1, round(math.sqrt(area / ratio))))
        top = int(torch.randint(0, h - eh + 1, (1,), generator=generator))
        left = int(torch.randint(0, w - ew + 1, (1,), generator=generator))
        x[i, :, :, top : top + eh, left : left + ew] = torch.rand(c, eh, ew, generator=generator) * 255
    return x


def augment(images: torch.Tensor, config: AugmentConfig, generator: torch.Generator | None = None) -> torch.Tensor:
    """The batch augmented, as uint8 again, in its original shape."""
    x, shape = _per_sample(images)
    if config.shift:
        x = random_shift(x, config.shift, generator)
    if config.jitter:
        x = colour_jitter(x, config.jitter, generator)
    if config.erase_p:
        x = random_erase(x, config, generator)
    return x.clamp(0, 255).round().to(torch.uint8).reshape(shape)


def observation_noise(rows: torch.Tensor, std: float, generator: torch.Generator | None = None) -> torch.Tensor:
    """Normalised low-dim rows with Gaussian noise of ``std`` added (each value of each step its own draw)."""
    if not std:
        return rows
    return rows + std * torch.randn(rows.shape, generator=generator, dtype=rows.dtype)
