"""BC: behavioural cloning of the last step of a window (``model.BCPolicy``), acting on a window of frames."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ...registry import Algorithm, Shapes, register
from .actor import WindowActor
from .config import BCConfig
from .model import BCPolicy

if TYPE_CHECKING:
    from ...checkpoint import Checkpoint
    from ...config import TrainConfig


@register
class BC(Algorithm):
    """The family's algorithm: ``policy`` is the module it trains, built from ``config``; the others subclass it."""

    name = "bc"
    config = BCConfig
    policy = BCPolicy

    def build(self, config: TrainConfig, shapes: Shapes) -> BCPolicy:
        return self.policy(shapes, config.model)

    def actor(self, checkpoint: Checkpoint) -> WindowActor:
        return WindowActor(checkpoint)
