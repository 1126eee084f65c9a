"""The multi-sensory fusion model of the BUDS seed: per-step features learned from the cameras and proprioception.

Each modality (every camera's frame, the proprioception) has an encoder to a diagonal
Gaussian over a latent of ``fusion_latent``; the posterior is their product with the prior
N(0, I) (a product of experts: precisions add, so a modality that is unsure weighs less),
and a decoder per modality reconstructs the current step from a sample of it. Trained on the
ELBO (squared reconstruction errors plus the KL to the prior) over every rendered step of
every demonstration, then each step's feature is its posterior mean. Unlike hand-picked
state, the latent sees what the cameras see: which object is in the hand, whether the stove
is lit.

Training is seeded (``discovery.seed``) and runs on the frames in a fixed order of draws, so
the same demonstrations and settings give the same features, and the same sidecars.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..models.encoders import mlp
from .config import DiscoveryConfig


def _conv_encoder(latent: int) -> nn.Sequential:
    """(N, 3, H, W) in [0, 1] -> (N, 2 * latent): four stride-2 convolutions, pooled to 4 x 4."""
    layers: list[nn.Module] = []
    for inp, out in ((3, 32), (32, 64), (64, 128), (128, 128)):
        layers += [nn.Conv2d(inp, out, 4, 2, 1), nn.ReLU()]
    return nn.Sequential(*layers, nn.AdaptiveAvgPool2d(4), nn.Flatten(), nn.Linear(128 * 4 * 4, 2 * latent))


def _conv_decoder(latent: int) -> nn.Sequential:
    """(N, latent) -> (N, 3, 64, 64) logits of each pixel's colour (resized to the frames' size after)."""
    layers: list[nn.Module] = [nn.Linear(latent, 128 * 4 * 4), nn.ReLU(), nn.Unflatten(1, (128, 4, 4))]
    for inp, out in ((128, 128), (128, 64), (64, 32)):
        layers += [nn.ConvTranspose2d(inp, out, 4, 2, 1), nn.ReLU()]
    return nn.Sequential(*layers, nn.ConvTranspose2d(32, 3, 4, 2, 1))


class FusionModel(nn.Module):
    def __init__(self, cameras: tuple[str, ...], proprio: int, latent: int) -> None:
        super().__init__()
        self.latent = latent
        self.image_encoders = nn.ModuleDict({c: _conv_encoder(latent) for c in cameras})
        self.image_decoders = nn.ModuleDict({c: _conv_decoder(latent) for c in cameras})
        self.proprio_encoder = nn.Sequential(mlp([proprio, 128, 128]), nn.Linear(128, 2 * latent))
        self.proprio_decoder = nn.Sequential(mlp([latent, 128, 128]), nn.Linear(128, proprio))

    def posterior(self, images: dict[str, torch.Tensor], proprio: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The product of the experts and the prior: (mean, log variance), each (N, latent)."""
        experts = [self.image_encoders[c](x) for c, x in images.items()] + [self.proprio_encoder(proprio)]
        means = [e[:, : self.latent] for e in experts]
        precisions = [torch.exp(-e[:, self.latent :].clamp(-8, 8)) for e in experts]
        total = 1.0 + sum(precisions)  # the prior N(0, I): precision 1, mean 0
        mean = sum(m * p for m, p in zip(means, precisions, strict=True)) / total
        return mean, -torch.log(total)

    def forward(self, images: dict[str, torch.Tensor], proprio: torch.Tensor) -> torch.Tensor:
        """The negative ELBO of the batch, per step."""
        mean, log_var = self.posterior(images, proprio)
        z = mean + torch.randn_like(mean) * (0.5 * log_var).exp()
        loss = F.mse_loss(self.proprio_decoder(z), proprio, reduction="none").sum(-1)
        for camera, x in images.items():
            reconstruction = torch.sigmoid(self.image_decoders[camera](z))
            if reconstruction.shape[-2:] != x.shape[-2:]:
                reconstruction = F.interpolate(reconstruction, size=x.shape[-2:], mode="bilinear")
            loss = loss + F.mse_loss(reconstruction, x, reduction="none").flatten(1).sum(-1)
        kl = -0.5 * (1 + log_var - mean.square() - log_var.exp()).sum(-1)
        return (loss + kl).mean()


def _images(frames: dict[str, np.ndarray], rows: np.ndarray) -> dict[str, torch.Tensor]:
    return {c: torch.from_numpy(f[rows]).permute(0, 3, 1, 2).float() / 255.0 for c, f in frames.items()}


def fusion_features(
    frames: dict[str, np.ndarray], proprio: np.ndarray, config: DiscoveryConfig, on_step=None
) -> np.ndarray:
    """The posterior mean (rows, latent) of every row of ``frames`` (camera -> (rows, H, W, 3) uint8, every
    demonstration's rendered steps side by side) with ``proprio`` (rows, D, normalised), after training the model
    on all of them; ``on_step()`` after each training step (progress)."""
    generator = torch.Generator().manual_seed(config.seed)
    torch.manual_seed(config.seed)
    model = FusionModel(tuple(frames), proprio.shape[1], config.fusion_latent)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    proprio_t = torch.from_numpy(proprio).float()
    rows = len(proprio)
    for _ in range(config.fusion_steps):
        batch = torch.randint(rows, (min(config.fusion_batch, rows),), generator=generator).numpy()
        loss = model(_images(frames, batch), proprio_t[batch])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if on_step is not None:
            on_step()
    model.eval()
    out = []
    with torch.no_grad():
        for start in range(0, rows, 256):
            chunk = np.arange(start, min(start + 256, rows))
            out.append(model.posterior(_images(frames, chunk), proprio_t[chunk])[0].numpy())
    return np.concatenate(out).astype(np.float64)
