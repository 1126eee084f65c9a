"""Action heads: a deterministic one (MSE) and a Gaussian mixture (negative log-likelihood), as in robomimic.

Actions reach the heads normalised to [-1, 1] (``learn.data.dataset.Stats``), so the
mixture's means are tanh-squashed into that range; its standard deviations are a softplus
with a floor. At evaluation the policy acts with its most likely mode's mean, or samples
with a tiny deviation ("low noise", robomimic's), so it picks a mode's mean rather than a
random point around it (``GMMHead``).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.distributions import Categorical, Independent, MixtureSameFamily, Normal

from ..errors import ConfigError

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


#: How a GMM head acts: the mean of its most likely mode, or a low-noise sample (a mode drawn by its weight).
ACTING = ("mode", "sample")


class GMMHead(nn.Module):
    """A mixture of ``modes`` diagonal Gaussians over the normalised action.

    Acting with ``mode`` takes the mean of the most likely component. ``sample`` (robomimic's
    low-noise evaluation) draws the component by its weight, so where two modes are about
    equally likely, as open and closed are for the gripper around a grasp, successive steps
    pick one and then the other and the gripper chatters: on 50 rollouts of
    ``pick_place_cube`` a BC-RNN succeeded 56% of the time sampling and 86% taking the mode.
    """

    def __init__(
        self, features: int, action_dim: int, modes: int = 5, min_std: float = 1e-4, acting: str = "mode"
    ) -> None:
        super().__init__()
        if acting not in ACTING:
            raise ConfigError(f"unknown GMM acting {acting!r}; known: {', '.join(ACTING)}")
        self.action_dim, self.modes, self.min_std, self.acting = action_dim, modes, min_std, acting
        self.means = nn.Linear(features, modes * action_dim)
        self.scales = nn.Linear(features, modes * action_dim)
        self.logits = nn.Linear(features, modes)

    def _means(self, x: torch.Tensor) -> torch.Tensor:
        """(..., modes, action): each mode's mean, squashed into the normalised range."""
        return torch.tanh(self.means(x).reshape(*x.shape[:-1], self.modes, self.action_dim))

    def distribution(self, x: torch.Tensor, *, low_noise: bool = False) -> MixtureSameFamily:
        means = self._means(x)
        if low_noise:
            scales = torch.full_like(means, LOW_NOISE_STD)
        else:
            scales = nn.functional.softplus(self.scales(x).reshape(means.shape)) + self.min_std
        components = Independent(Normal(means, scales), 1)
        return MixtureSameFamily(Categorical(logits=self.logits(x)), components)

    def loss(self, x: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return -self.distribution(x).log_prob(actions).mean()

    def act(self, x: torch.Tensor) -> torch.Tensor:
        if self.acting == "sample":
            return self.distribution(x, low_noise=True).sample()
        # The mode is read off the layers: building the mixture to look inside it took a policy node 0.2 ms a step.
        best = self.logits(x).argmax(-1)
        return torch.take_along_dim(self._means(x), best[..., None, None], dim=-2).squeeze(-2)
