"""HBC (robomimic's hierarchical BC) on given segments: a planner picks the skill and the subgoal, BC-RNN acts toward
the subgoal."""

from __future__ import annotations

from ...registry import register
from ..bc_rnn import BCRNN
from .actor import PlanningActor
from .config import HBCConfig
from .model import HBCPolicy


@register
class HBC(BCRNN):
    name = "hbc"
    config = HBCConfig
    policy = HBCPolicy

    def actor(self, checkpoint) -> PlanningActor:
        return PlanningActor(checkpoint)
