"""BC-RNN's settings: the BC family's, and its LSTM."""

from __future__ import annotations

from dataclasses import dataclass

from ...settings import bounded
from ..bc.config import BCConfig


@dataclass(frozen=True)
class BCRNNConfig(BCConfig):
    rnn_hidden: int = bounded(400, ge=1)
    rnn_layers: int = bounded(2, ge=1)
    sequence_loss: bool = False  # supervise every step of the window (robomimic), not only the last (model.py)
