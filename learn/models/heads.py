"""Action heads: a deterministic one (MSE) and a Gaussian mixture (negative log-likelihood), as in robomimic.

Actions reach the heads normalised to [-1, 1] (``learn.data.dataset.Stats``), so the
mixture's means are tanh-squashed into that range; its standard deviations are a softplus
with a floor, and at evaluation the policy samples with a tiny deviation ("low noise"), so
it picks a mode's mean rather than a random point around it.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.distributions import Categorical, Independent, MixtureSameFamily, Normal

#: Standard deviation used when sampling at evaluation.
LOW_NOISE_STD = 1e-4


class DeterministicHead(nn.Module):
    """A linear regression of the normalised action (not squashed: a tanh never reaches the range's ends)."""

    def __init__(self, features: int, action_dim: int) -> None:
        super().__init__()
        self.out = nn.Linear(features, action_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out(x)

    def loss(self, x: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return nn.functional.mse_loss(self(x), actions)

    def act(self, x: torch.Tensor) -> torch.Tensor:
        return self(x)


class GMMHead(nn.Module):
    def __init__(self, features: int, action_dim: int, modes: int = 5, min_std: float = 1e-4) -> None:
        super().__init__()
        self.action_dim, self.modes, self.min_std = action_dim, modes, min_std
        self.means = nn.Linear(features, modes * action_dim)
        self.scales = nn.Linear(features, modes * action_dim)
        self.logits = nn.Linear(features, modes)

    def distribution(self, x: torch.Tensor, *, low_noise: bool = False) -> MixtureSameFamily:
        shape = (*x.shape[:-1], self.modes, self.action_dim)
        means = torch.tanh(self.means(x).reshape(shape))
        if low_noise:
            scales = torch.full_like(means, LOW_NOISE_STD)
        else:
            scales = nn.functional.softplus(self.scales(x).reshape(shape)) + self.min_std
        components = Independent(Normal(means, scales), 1)
        return MixtureSameFamily(Categorical(logits=self.logits(x)), components)

    def loss(self, x: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return -self.distribution(x).log_prob(actions).mean()

    def act(self, x: torch.Tensor) -> torch.Tensor:
        return self.distribution(x, low_noise=True).sample()
