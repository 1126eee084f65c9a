"""One step of a trained ``nn.LSTM`` for many states at once, all fed the same input, in place.

The streaming actor (``actor.py``) advances ``history`` LSTM states by one frame per control
step, every state fed the same frame. ``nn.LSTM`` cannot see that the input is shared: it
projects the frame once per state and allocates new states, and on the CPU it runs oneDNN's
RNN primitive, which is costly for a single time step (the recipe's 2 x 400 LSTM, ten states:
2.0 ms here, 1.3 ms this way; one state: 7 ms, 0.35 ms). This computes the same equations
(PyTorch's, gates in its order i, f, g, o) with the module's weights: the first layer's input
projection once for all states, one product with the recurrent weights per layer, which the
caller may compute ahead (``recurrent``: they need the states, not the input), writing the
new ``h`` and ``c`` into the caller's tensors. Only the order of the sums differs from
``nn.LSTM``'s, by float rounding (about 1e-7).
"""

from __future__ import annotations

import torch
from torch import nn


def _transposed(weight: torch.Tensor) -> torch.Tensor:
    return weight.detach().t().contiguous()


class LSTMStep:
    def __init__(self, lstm: nn.LSTM) -> None:
        if lstm.bidirectional or lstm.proj_size or not lstm.bias:
            raise ValueError("LSTMStep steps a one-directional nn.LSTM with biases and no projection")
        self.layers = lstm.num_layers
        # Transposed copies, laid out as the products read them: 15% faster here than through transposed views.
        # So the weights are those of the module when this was made (the actor makes it from a loaded checkpoint).
        self.input_weights = [_transposed(getattr(lstm, f"weight_ih_l{k}")) for k in range(self.layers)]
        self.recurrent_weights = [_transposed(getattr(lstm, f"weight_hh_l{k}")) for k in range(self.layers)]
        self.biases = [
            (getattr(lstm, f"bias_ih_l{k}") + getattr(lstm, f"bias_hh_l{k}")).detach() for k in range(self.layers)
        ]

    @torch.inference_mode()
    def recurrent(self, h: torch.Tensor) -> list[torch.Tensor]:
        """Per layer, ``h`` times the recurrent weights plus both biases (N, 4 * hidden): the part of the next step's
        gates that its input does not change, so it can be computed before the input is there."""
        return [torch.addmm(self.biases[k], h[k], self.recurrent_weights[k]) for k in range(self.layers)]

    @torch.inference_mode()
    def row(
        self, x: torch.Tensor, h: torch.Tensor, c: torch.Tensor, recurrent: list[torch.Tensor], n: int
    ) -> torch.Tensor:
        """The top layer's new ``h`` (1, hidden) of state ``n`` alone fed ``x``, from ``recurrent`` (that of every
        state, left as it is); nothing is written. One row's products read the same weights at a tenth of the
        arithmetic, so the one answer a step waits for need not wait for the other states."""
        inputs = x
        for k in range(self.layers):
            gates = torch.addmm(recurrent[k][n : n + 1], inputs, self.input_weights[k])
            i, f, g, o = gates.chunk(4, dim=1)
            cell = c[k, n : n + 1] * f.sigmoid() + i.sigmoid() * g.tanh()
            inputs = o.sigmoid() * cell.tanh()
        return inputs

    @torch.inference_mode()
    def __call__(
        self, x: torch.Tensor, h: torch.Tensor, c: torch.Tensor, recurrent: list[torch.Tensor] | None = None
    ) -> torch.Tensor:
        """Feed ``x`` (1, F) to every state of ``h``, ``c`` (layers, N, hidden), updating them in place; returns
        the top layer's new ``h`` (N, hidden), a view of ``h``. ``recurrent``: ``self.recurrent(h)``, if it was
        computed already (it is used up)."""
        if recurrent is None:
            recurrent = self.recurrent(h)
        for k in range(self.layers):
            if k == 0:  # the shared frame: projected once, broadcast to every state
                gates = recurrent[0].add_(torch.mm(x, self.input_weights[0]))
            else:
                gates = torch.addmm(recurrent[k], h[k - 1], self.input_weights[k])
            i, f, g, o = gates.chunk(4, dim=1)
            c[k].mul_(f.sigmoid_()).addcmul_(i.sigmoid_(), g.tanh_())
            torch.mul(o.sigmoid_(), torch.tanh(c[k]), out=h[k])
        return h[-1]
