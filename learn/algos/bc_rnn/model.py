"""BC-RNN: an LSTM over the window's steps; the action of the last step from its output."""

from __future__ import annotations

import torch
from torch import nn

from ...models.encoders import mlp
from ..bc.model import WINDOW_ACTIONS, BCPolicy


class BCRNNPolicy(BCPolicy):
    def build(self, step_features: int) -> tuple[nn.Module, int]:
        c = self.config
        self.rnn = nn.LSTM(step_features, c.rnn_hidden, c.rnn_layers, batch_first=True)
        return mlp([c.rnn_hidden, *c.hidden]) if c.hidden else nn.Identity(), (c.hidden or (c.rnn_hidden,))[-1]

    def step_features(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """(N, T, F): the LSTM's output at every step of the window."""
        out, _ = self.rnn(self.step_inputs(batch))
        return self.body(out)

    def features(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.step_features(batch)[:, -1]

    def loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """With ``sequence_loss``, every step of the window is supervised with the action that answered it
        (robomimic's BC-RNN), not only the last. More signal per sequence, but on 50 scripted demonstrations of
        ``pick_place_cube`` it overfit sooner (validation NLL rising from step 2,500 at lr 1e-3) and succeeded
        62% of the time against 86% for the last step alone (6,000 steps, 50 rollouts), so it is off by default."""
        if not self.config.sequence_loss:
            return super().loss(batch)
        return self.head.loss(self.step_features(batch), batch[WINDOW_ACTIONS].float())
