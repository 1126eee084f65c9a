"""BUDS's meta-controller: a conditional VAE that outputs the skill and its subgoal's latent from the observation.

Given the current observation o, the decoder maps (o, z) to the skill's logits and omega; the
posterior q(z | o, skill, omega) is the encoder it is trained with, the ELBO being the
skill's cross-entropy (on logits), omega's squared error and ``kl_weight`` times KL(q || N(0, I)).
Acting, z is drawn from the prior N(0, I), so the controller can choose among the ways the
demonstrations went on from a state, where a regressor would average them. Its target omega is
the chosen skill's subgoal encoder's reading of the true subgoal, held fixed (detached): the
skills learn what omega means, the controller only to say it.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ...models.encoders import ObservationEncoder, mlp
from ...registry import Shapes
from .config import BUDSConfig


class MetaController(nn.Module):
    def __init__(self, shapes: Shapes, config: BUDSConfig) -> None:
        super().__init__()
        self.config = config
        self.skills = shapes.skills
        self.encoder = ObservationEncoder(
            shapes.low_dims, shapes.cameras, config.image_features, config.resnet_stages, shapes.language_dim
        )
        observation = sum(self.encoder.dims().values())
        hidden, latent, goal = config.meta_hidden, config.meta_latent, config.goal_latent
        self.posterior = mlp([observation + shapes.skills + goal, *hidden, 2 * latent], last_activation=False)
        self.decoder = mlp([observation + latent, *hidden])
        self.skill_head = nn.Linear(hidden[-1], shapes.skills)
        self.goal_head = nn.Linear(hidden[-1], goal)

    def observation(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """The window's last step, encoded (N, F): the controller decides from the current observation."""
        return torch.cat([v[:, -1] for v in self.encoder(batch).values()], dim=-1)

    def decode(self, observation: torch.Tensor, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.decoder(torch.cat([observation, z], dim=-1))
        return self.skill_head(h), self.goal_head(h)

    def forward(
        self, batch: dict[str, torch.Tensor], skill: torch.Tensor, goal: torch.Tensor, open: torch.Tensor | None = None
    ) -> dict[str, torch.Tensor]:
        """The ELBO's terms for the true ``skill`` (N,) and omega ``goal`` (N, goal_latent); with ``open`` (K,
        bool), the closed skills' logits are masked out before the cross-entropy (on logits, not probabilities)."""
        o = self.observation(batch)
        one_hot = F.one_hot(skill, self.skills).float()
        mean, log_var = self.posterior(torch.cat([o, one_hot, goal], dim=-1)).chunk(2, dim=-1)
        z = mean + torch.randn_like(mean) * (0.5 * log_var).exp()
        logits, omega = self.decode(o, z)
        if open is not None:
            logits = logits.masked_fill(~open, float("-inf"))
        kl = -0.5 * (1 + log_var - mean.square() - log_var.exp()).sum(-1).mean()
        return {"skill_loss": F.cross_entropy(logits, skill), "subgoal_loss": F.mse_loss(omega, goal), "kl": kl}

    @torch.no_grad()
    def sample(
        self, batch: dict[str, torch.Tensor], generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The skill logits (N, K) and omega (N, goal_latent) decoded with z drawn from the prior."""
        o = self.observation(batch)
        z = torch.randn(o.shape[0], self.config.meta_latent, generator=generator, dtype=o.dtype)
        return self.decode(o, z)
