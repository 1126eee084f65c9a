"""HBC: a planner that picks the skill and the subgoal from the current observation, and BC-RNN conditioned on the
subgoal for the actions.

robomimic's hierarchical BC with the segments given (``data.skills``: the expert's phases or a
discovery run's): each step is labelled with its skill and its subgoal, the state 30 steps on
within its segment (``learn.data.skills``). The low level is BC-RNN with the subgoal beside
every step's features, trained on the true subgoal (with a little noise); the planner is an
MLP over the window's last step, trained with the cross-entropy of its skill logits (logits:
the reference code applied it to softmax outputs) and the squared error of its subgoal. Acting,
the planner's subgoal stands in for the true one (``actor.PlanningActor``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from ...errors import ConfigError
from ...models.encoders import mlp
from ...registry import Shapes
from ..bc_rnn.model import BCRNNPolicy
from .config import HBCConfig
from .seen import SeenSkills


@dataclass(frozen=True)
class Plan:
    """What a hierarchical policy's planner picked for each row: the skill, and the subgoal the low level reads
    from the batch under ``key`` (HBC's is a state, ``subgoal``; BUDS's a subgoal encoder's latent, ``omega``)."""

    skill: torch.Tensor  # (N,) skill indices
    subgoal: torch.Tensor  # (N, D)
    key: str

    def inputs(self) -> dict[str, torch.Tensor]:
        """The plan as the low level's batch keys."""
        return {"skill": self.skill, self.key: self.subgoal}


class HBCPolicy(BCRNNPolicy):
    def __init__(self, shapes: Shapes, config: HBCConfig) -> None:
        if not shapes.skills:
            raise ConfigError("hbc learns from segments: set data.skills to expert (the scripted expert's phases) or "
                              "to a `reel discover` run's id", "data.skills")  # fmt: skip
        self.subgoal_dim = sum(shapes.low_dims.values())  # every low-dim observation of the subgoal's state
        super().__init__(shapes, config)
        observation = sum(self.encoder.dims().values())
        self.planner = mlp([observation, *config.planner_hidden])
        self.skill_head = nn.Linear(config.planner_hidden[-1], shapes.skills)
        self.subgoal_head = nn.Linear(config.planner_hidden[-1], self.subgoal_dim)
        self.seen = SeenSkills(shapes.skills)

    def build(self, step_features: int) -> tuple[nn.Module, int]:
        return super().build(step_features + self.subgoal_dim)

    def step_inputs(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """BC-RNN's inputs with the subgoal beside every step."""
        steps = super().step_inputs(batch)
        goal = batch["subgoal"].float()
        if self.training and self.config.subgoal_noise:
            goal = goal + self.config.subgoal_noise * torch.randn_like(goal)
        return torch.cat([steps, goal[:, None].expand(-1, steps.shape[1], -1)], dim=-1)

    def plan_features(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.planner(super().step_inputs(batch)[:, -1])

    def forward(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        self.seen.note(batch["skill"])
        action = self.loss(batch)
        plan = self.plan_features(batch)
        skill = F.cross_entropy(self.skill_head(plan), batch["skill"].long())
        subgoal = F.mse_loss(self.subgoal_head(plan), batch["subgoal"].float())
        loss = action + self.config.skill_weight * skill + self.config.subgoal_weight * subgoal
        return {"loss": loss, "action_loss": action, "skill_loss": skill, "subgoal_loss": subgoal}

    @torch.no_grad()
    def plan(self, batch: dict[str, torch.Tensor], generator: torch.Generator | None = None) -> Plan:
        """The skill (its index, among those trained on) and the subgoal the planner picks for the window's last
        step; deterministic (``generator`` is for planners that sample)."""
        features = self.plan_features(batch)
        return Plan(self.seen.pick(self.skill_head(features)), self.subgoal_head(features), "subgoal")
