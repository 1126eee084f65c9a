"""HBC's settings: BC-RNN's for the low level, and the planner that picks the skill and the subgoal."""

from __future__ import annotations

from dataclasses import dataclass

from ...settings import bounded
from ..bc_rnn.config import BCRNNConfig


@dataclass(frozen=True)
class HBCConfig(BCRNNConfig):
    planner_hidden: tuple[int, ...] = bounded((256, 256), ge=1)  # the planner's MLP over the current observation
    meta_every: int = bounded(5, ge=1)  # control steps between plans: 5 at 20 Hz is the dissertation's 4 Hz
    skill_weight: float = bounded(1.0, ge=0)  # of the planner's cross-entropy on the skill, in the loss
    subgoal_weight: float = bounded(1.0, ge=0)  # of the planner's squared error on the subgoal, in the loss
    #: std of the Gaussian noise added to the subgoal the low level is trained on (normalised units): it acts on
    #: the planner's prediction, never on the true subgoal, and must not rely on its exactness
    subgoal_noise: float = bounded(0.1, ge=0)
