"""One skill's policy, pi_k(a | s, omega): BC-RNN with the subgoal's latent omega beside every step of the window.

omega is the skill's own subgoal encoder's reading of the subgoal state (the state 30 steps on
within the segment), trained with the policy through the action loss; the meta-controller
learns to output it. Every input is perturbed in training (``input_noise``), so the policy
tolerates the meta-controller's imprecise omega and states a little off the demonstrations.
"""

from __future__ import annotations

import torch
from torch import nn

from ...models.encoders import mlp
from ...registry import Shapes
from ..bc_rnn.model import BCRNNPolicy
from .config import BUDSConfig

#: The batch key of omega, the subgoal's latent that a skill's policy is conditioned on.
OMEGA = "omega"


class SkillPolicy(BCRNNPolicy):
    def __init__(self, shapes: Shapes, config: BUDSConfig, subgoal_dim: int) -> None:
        super().__init__(shapes, config)
        self.goal_encoder = mlp([subgoal_dim, *config.goal_hidden, config.goal_latent], last_activation=False)

    def build(self, step_features: int) -> tuple[nn.Module, int]:
        return super().build(step_features + self.config.goal_latent)

    def noisy(self, x: torch.Tensor) -> torch.Tensor:
        if self.training and self.config.input_noise:
            return x + self.config.input_noise * torch.randn_like(x)
        return x

    def omega(self, subgoal: torch.Tensor) -> torch.Tensor:
        """The subgoal state (N, D), normalised, as this skill reads it (N, goal_latent)."""
        return self.goal_encoder(self.noisy(subgoal.float()))

    def step_inputs(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        steps = self.noisy(super().step_inputs(batch))
        goal = batch[OMEGA]
        return torch.cat([steps, goal[:, None].expand(-1, steps.shape[1], -1)], dim=-1)
