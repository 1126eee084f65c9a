"""BC: the action of a window's last step from that step's observations, through an MLP and an action head.

What the family shares lives here too: a batch as ``learn.data`` gives it (``obs/<key>`` as
(N, T, D), ``image/<camera>`` as (N, T, 3, H, W) uint8, ``language`` as (N, L), ``action`` as
(N, horizon, A), normalised), the observation encoder, the head, the loss and acting;
BC-RNN and BC-Transformer only turn the window into features otherwise (``build`` and
``features``).
"""

from __future__ import annotations

import torch
from torch import nn

from ...models.encoders import ObservationEncoder, mlp
from ...models.heads import DeterministicHead, GMMHead
from ...registry import Shapes
from .config import BCConfig

#: The batch key of the actions answering each observation of the window (``learn.data.dataset``).
WINDOW_ACTIONS = "window_action"


def make_head(config: BCConfig, features: int, action_dim: int) -> nn.Module:
    if config.head == "gmm":
        return GMMHead(features, action_dim, config.modes, config.min_std, config.gmm_acting)
    return DeterministicHead(features, action_dim)


class BCPolicy(nn.Module):
    def __init__(self, shapes: Shapes, config: BCConfig) -> None:
        super().__init__()
        self.config = config
        self.encoder = ObservationEncoder(
            shapes.low_dims, shapes.cameras, config.image_features, config.resnet_stages, shapes.language_dim
        )
        self.body, features = self.build(sum(self.encoder.dims().values()))
        self.head = make_head(config, features, shapes.action_dim)

    def build(self, step_features: int) -> tuple[nn.Module, int]:
        hidden = self.config.hidden
        return (mlp([step_features, *hidden]) if hidden else nn.Identity()), (hidden or (step_features,))[-1]

    def step_inputs(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """(N, T, F): every step of the window encoded, what the body reads (BC-RNN's LSTM, at every step)."""
        return torch.cat(list(self.encoder(batch).values()), dim=-1)

    def features(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.body(self.step_inputs(batch)[:, -1])

    def loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.head.loss(self.features(batch), batch["action"][:, 0].float())

    def forward(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The training loss (``forward`` is what DistributedDataParallel wraps to average the gradients)."""
        return {"loss": self.loss(batch)}

    @torch.no_grad()
    def act(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.head.act(self.features(batch))
