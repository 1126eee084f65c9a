"""BC-RNN acting in one LSTM step per control step, computing exactly what the window would.

Trained on windows of ``history`` steps from a zero state, the policy at step ``t`` is the
LSTM run over the frames ``t - history + 1 .. t`` (the first frame repeated before the
episode's start). Re-running the window at every step reads the LSTM's weights ``history``
times per action, and at batch 1 that memory traffic is the cost (about 12 ms for the
recipe's 2 x 400 LSTM over 10 steps here). Instead the actor keeps ``history`` windows in
flight as one batch, row ``j`` the window that ends ``j`` steps from now: each step feeds the
new frame to all of them at once (the weights read once), row 0 is complete and gives the
action, and a fresh window from the zero state joins at the back. At an episode's start the
rows begin as the window's padding would leave them. Each frame is also encoded once,
not ``history`` times.
"""

from __future__ import annotations

import numpy as np
import torch

from ...acting import PolicyStep
from ..bc.actor import WindowActor

State = tuple[torch.Tensor, torch.Tensor]


class StreamingActor(WindowActor):
    def __init__(self, checkpoint) -> None:
        super().__init__(checkpoint)
        self._state: State | None = None  # the windows in flight; None: the next frame begins an episode

    def reset(self, language: str = "") -> None:
        super().reset(language)
        self._state = None

    def _padding(self, x: torch.Tensor) -> State:
        """Row ``j``: the LSTM state after ``history - 1 - j`` copies of the first frame ``x``, from zero."""
        rnn, steps = self.checkpoint.model.rnn, self.spec.history
        h = torch.zeros(rnn.num_layers, 1, rnn.hidden_size)
        states = [(h, torch.zeros_like(h))]
        for _ in range(steps - 1):
            _, state = rnn(x, states[-1])
            states.append(state)
        rows = [states[steps - 1 - j] for j in range(steps)]
        return torch.cat([s[0] for s in rows], dim=1), torch.cat([s[1] for s in rows], dim=1)

    @torch.no_grad()
    def act(self, frame: dict[str, np.ndarray]) -> PolicyStep:
        model = self.checkpoint.model
        batch = {k: torch.from_numpy(v)[None, None] for k, v in self._normalised(frame).items()}
        if self.text is not None:
            batch["language"] = self._instruction()
        x = torch.cat(list(model.encoder(batch).values()), dim=-1)  # (1, 1, F): this frame's features
        if self._state is None:
            self._state = self._padding(x)
        windows = self._state[0].shape[1]
        out, (h, c) = model.rnn(x.expand(windows, 1, -1), self._state)
        fresh = torch.zeros_like(h[:, :1])
        self._state = torch.cat([h[:, 1:], fresh], dim=1), torch.cat([c[:, 1:], fresh], dim=1)
        action = model.head.act(model.body(out[:1, -1]))  # row 0: the window ending at this step
        return PolicyStep(np.asarray(self.checkpoint.stats.denormalize("action", action[0].numpy()), dtype=float))
