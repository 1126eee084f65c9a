"""BUDS's meta-controller: a skill classifier and a conditional VAE for the chosen skill's subgoal latent.

From the current observation o, a classifier gives the skill's logits; the decoder maps (o, the
skill, z) to omega, and the posterior q(z | o, skill, omega) is the encoder it is trained with,
the ELBO being omega's squared error and ``kl_weight`` times KL(q || N(0, I)), beside the
classifier's cross-entropy (on logits). Acting, the most likely skill is chosen from o and z is
drawn from the prior N(0, I) for its omega, so the controller can choose among the ways the
demonstrations reached that skill's subgoal, where a regressor would average them.

The skill is not decoded from z (as it was here until LOTUS's lifelong runs showed what that
does): the posterior sees the skill, so z comes to carry it and a z drawn from the prior picks a
skill at random among those a state's z-space was given to. Once a library grows, an earlier
task's rollouts then reached for the new tasks' skills (142 of suite_goal's 300 rollouts of
earlier tasks; 2 of those 142 succeeded, 70 of the other 158). The reference LOTUS code, too,
classifies the skill from the observation and keeps z for the subgoal. omega's target is the
chosen skill's subgoal encoder's reading of the true subgoal, held fixed (detached): the skills
learn what omega means, the controller only to say it.
"""

from __future__ import annotations

from collections.abc import Callable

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
        self.classifier = mlp([observation, *hidden])
        self.skill_head = nn.Linear(hidden[-1], shapes.skills)
        self.decoder = mlp([observation + shapes.skills + latent, *hidden])
        self.goal_head = nn.Linear(hidden[-1], goal)

    def observation(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """The window's last step, encoded (N, F): the controller decides from the current observation."""
        return torch.cat([v[:, -1] for v in self.encoder(batch).values()], dim=-1)

    def logits(self, observation: torch.Tensor) -> torch.Tensor:
        """The skills' logits (N, K) for the encoded observation."""
        return self.skill_head(self.classifier(observation))

    def omega(self, observation: torch.Tensor, skill: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """The subgoal latent (N, goal_latent) of ``skill`` (N,) decoded with ``z``."""
        one_hot = F.one_hot(skill, self.skills).to(observation.dtype)
        return self.goal_head(self.decoder(torch.cat([observation, one_hot, z], dim=-1)))

    def forward(
        self, batch: dict[str, torch.Tensor], skill: torch.Tensor, goal: torch.Tensor, open: torch.Tensor | None = None
    ) -> dict[str, torch.Tensor]:
        """The ELBO's terms for the true ``skill`` (N,) and omega ``goal`` (N, goal_latent); with ``open`` (K,
        bool), the closed skills' logits are masked out before the cross-entropy (on logits, not probabilities)."""
        o = self.observation(batch)
        one_hot = F.one_hot(skill, self.skills).float()
        mean, log_var = self.posterior(torch.cat([o, one_hot, goal], dim=-1)).chunk(2, dim=-1)
        z = mean + torch.randn_like(mean) * (0.5 * log_var).exp()
        logits, omega = self.logits(o), self.omega(o, skill, z)
        if open is not None:
            logits = logits.masked_fill(~open, float("-inf"))
        kl = -0.5 * (1 + log_var - mean.square() - log_var.exp()).sum(-1).mean()
        return {"skill_loss": F.cross_entropy(logits, skill), "subgoal_loss": F.mse_loss(omega, goal), "kl": kl}

    @torch.no_grad()
    def plan(
        self,
        batch: dict[str, torch.Tensor],
        pick: Callable[[torch.Tensor], torch.Tensor],
        generator: torch.Generator | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The skill ``pick`` takes from the logits (N,) and its omega (N, goal_latent), z drawn from the prior."""
        o = self.observation(batch)
        skill = pick(self.logits(o))
        z = torch.randn(o.shape[0], self.config.meta_latent, generator=generator, dtype=o.dtype)
        return skill, self.omega(o, skill, z)
