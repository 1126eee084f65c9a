"""BC-RNN acting in one LSTM step per control step, computing exactly what the window would.

Trained on windows of ``history`` steps from a zero state, the policy at step ``t`` is the
LSTM run over the frames ``t - history + 1 .. t`` (the first frame repeated before the
episode's start). Re-running the window at every step reads the LSTM's weights ``history``
times per action, and at batch 1 that memory traffic is the cost (about 12 ms for the
recipe's 2 x 400 LSTM over 10 steps here). Instead the actor keeps ``history`` windows in
flight as the rows of one batch, each ending at a different step to come: each step feeds
the new frame to all of them at once (``LSTMStep``: the weights read once, the frame
projected once), the row whose window ends now gives the action, and it starts over from the
zero state as the window that ends ``history`` steps from now. The rows are a ring (``_front``
is the row that ends next), so no state moves and none is allocated per step.

Only the answer is waited for, and only one row gives it. So ``act`` steps that row alone
(``LSTMStep.row``: one state's products, a tenth of the arithmetic), and a policy node calls
``prepare_next`` once its answer is on its way: the frame is fed to every window and the next
step's recurrent products (they need the states, not the frame) are computed while the robot
steps. For the recipe on this project's 2-core AMD machine, an answer's LSTM work went from
3.2 ms (one batched product waited for, two prepared) to 0.4 ms this way; ``act`` catches up
itself when no one asked it to prepare.

At an episode's start the rows begin as the window's padding leaves them: the row that ends
in ``j`` steps has seen ``history - 1 - j`` copies of the first frame. Those states are the
prefixes of one run over the copies, so one row is stepped ``history - 1`` times, each state
kept in its row: for the recipe, an episode's first answer takes 5 to 6 ms here, where padding
with ``nn.LSTM`` took 55 to 75 ms. Both kinds of step run once at load, so no episode's first
answer is their first call (MKL's first product alone took milliseconds). Each frame is also
encoded once, not ``history`` times.
"""

from __future__ import annotations

import numpy as np
import torch

from ...acting import PolicyStep
from ..bc.actor import WindowActor
from .lstm_step import LSTMStep


class StreamingActor(WindowActor):
    def __init__(self, checkpoint) -> None:
        super().__init__(checkpoint)
        rnn = checkpoint.model.rnn
        self._lstm = LSTMStep(rnn)
        rows = (rnn.num_layers, self.spec.history, rnn.hidden_size)
        self._h, self._c = torch.zeros(rows), torch.zeros(rows)  # the windows in flight, one row each
        self._front = 0  # the row whose window ends at the next step
        self._recurrent: list[torch.Tensor] | None = None  # the next step's recurrent products, once prepared
        self._unfed: torch.Tensor | None = None  # the frame answered but not yet fed to every window
        self._started = False  # False: the next frame begins an episode
        self._advance(torch.zeros(1, rnn.input_size))  # the warm-up: every kind of step, once
        self._feed()
        self._started = False  # the warm-up's windows are no episode's

    def reset(self, language: str = "") -> None:
        super().reset(language)
        self._started = False

    def _pad(self, x: torch.Tensor) -> None:
        """Each row as the window's padding leaves it: the row that ends in ``j`` steps after ``history - 1 - j``
        copies of the first frame's features ``x``, from the zero state."""
        self._h.zero_()
        self._c.zero_()
        self._front = 0
        self._recurrent = self._unfed = None  # of the windows just dropped
        for j in range(self.spec.history - 2, -1, -1):  # row j: row j + 1's state and one copy more
            self._h[:, j] = self._h[:, j + 1]
            self._c[:, j] = self._c[:, j + 1]
            self._lstm(x, self._h[:, j : j + 1], self._c[:, j : j + 1])
        self._started = True

    def _advance(self, x: torch.Tensor) -> torch.Tensor:
        """The LSTM's output (1, hidden) for the window that ends with the frame whose features are ``x`` (1, F).
        Only that row is stepped now; the frame is fed to every window later (``_feed``)."""
        if not self._started:
            self._pad(x)
        self._feed()  # the previous frame, when no one asked for it to be fed ahead
        if self._recurrent is None:
            self._recurrent = self._lstm.recurrent(self._h)
        self._unfed = x
        return self._lstm.row(x, self._h, self._c, self._recurrent, self._front)

    def _feed(self) -> None:
        """Feed the frame answered last to every window; the row whose window ended with it then starts the window
        that ends ``history`` steps from now."""
        if self._unfed is None:
            return
        front = self._front
        self._lstm(self._unfed, self._h, self._c, self._recurrent)
        self._recurrent = self._unfed = None
        self._h[:, front].zero_()
        self._c[:, front].zero_()
        self._front = (front + 1) % self.spec.history

    def prepare_next(self) -> None:
        """The rest of this step and the next one's recurrent products, ahead of its frame (the policy node calls
        this once its answer is out)."""
        if self._started:
            self._feed()
            self._recurrent = self._lstm.recurrent(self._h)

    @torch.inference_mode()  # no autograd bookkeeping at all: 9% of a step here, against no_grad
    def act(self, frame: dict[str, np.ndarray]) -> PolicyStep:
        model = self.checkpoint.model
        batch = {k: torch.from_numpy(v)[None, None] for k, v in self._normalised(frame).items()}
        if self.text is not None:
            batch["language"] = self._instruction()
        x = model.step_inputs(batch)[0]  # (1, F): this frame's features
        action = model.head.act(model.body(self._advance(x)))
        return PolicyStep(np.asarray(self.checkpoint.stats.denormalize("action", action[0].numpy()), dtype=float))
