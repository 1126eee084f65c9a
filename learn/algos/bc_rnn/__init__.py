"""BC-RNN (robomimic's): an LSTM over a window of observations, acting on the same window of frames as BC."""

from __future__ import annotations

from ...registry import register
from ..bc import BC
from .actor import StreamingActor
from .config import BCRNNConfig
from .model import BCRNNPolicy


@register
class BCRNN(BC):
    name = "bc_rnn"
    config = BCRNNConfig
    policy = BCRNNPolicy

    def actor(self, checkpoint) -> StreamingActor:
        return StreamingActor(checkpoint)
