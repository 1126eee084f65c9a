"""BUDS: one goal-conditioned policy per skill and a meta-controller that picks the skill and its subgoal.

Trained on segments (``data.skills``: a ``reel discover`` run's id, or the expert's phases),
everything in one module with one optimizer, as the trainer wants: each batch's rows train the
policy of their own skill (``skill.SkillPolicy``; each skill's loss weighted by its share of
the batch, so the sum is the batch's mean) and the meta-controller (``meta.MetaController``)
on every row. The dissertation trains the skills first and the controller after, on the
skills' frozen subgoal encoders; here the controller's target omega is detached, which keeps
the skills' training as it would be alone, and the controller's target moves only while the
skills still learn.

Acting (``hbc.actor.PlanningActor``), every ``meta_every`` steps the controller decodes a
skill and omega with z ~ N(0, I), the skill among those the run was trained on
(``hbc.seen.SeenSkills``), and that skill's policy acts on the window with omega.
"""

from __future__ import annotations

import torch
from torch import nn

from ...errors import ConfigError
from ...registry import Shapes
from ..hbc.model import Plan
from ..hbc.seen import SeenSkills
from .config import BUDSConfig
from .meta import MetaController
from .skill import GOAL, SkillPolicy


class BUDSPolicy(nn.Module):
    def __init__(self, shapes: Shapes, config: BUDSConfig) -> None:
        super().__init__()
        if not shapes.skills:
            raise ConfigError("buds learns from segments: set data.skills to a `reel discover` run's id (or to "
                              "expert, the scripted expert's phases)", "data.skills")  # fmt: skip
        self.config = config
        self.subgoal_dim = sum(shapes.low_dims.values())  # every low-dim observation of the subgoal's state
        self.skills = nn.ModuleList(SkillPolicy(shapes, config, self.subgoal_dim) for _ in range(shapes.skills))
        self.meta = MetaController(shapes, config)
        self.seen = SeenSkills(shapes.skills)

    def forward(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        skill = batch["skill"].long()
        self.seen.note(skill)
        action = torch.zeros(())
        goal = torch.zeros(len(skill), self.config.goal_latent)  # each row's omega, the controller's target
        for k in skill.unique().tolist():
            rows = skill == k
            policy = self.skills[k]
            part = {key: value[rows] for key, value in batch.items()}
            part[GOAL] = policy.omega(part["subgoal"])
            goal[rows] = part[GOAL].detach()
            action = action + policy.loss(part) * rows.float().mean()
        meta = self.meta(batch, skill, goal)
        c = self.config
        loss = action + c.skill_weight * meta["skill_loss"] + c.subgoal_weight * meta["subgoal_loss"]
        return {"loss": loss + c.kl_weight * meta["kl"], "action_loss": action, **meta}

    @torch.no_grad()
    def plan(self, batch: dict[str, torch.Tensor], generator: torch.Generator | None = None) -> Plan:
        """The skill (among those trained on) and omega the meta-controller decodes for the window's last step."""
        logits, omega = self.meta.sample(batch, generator)
        return Plan(self.seen.pick(logits), omega, GOAL)

    @torch.no_grad()
    def act(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """Each row's action from the policy of its skill (``batch["skill"]``), toward its omega."""
        skill = batch["skill"].long()
        actions = None
        for k in skill.unique().tolist():
            rows = skill == k
            action = self.skills[k].act({key: value[rows] for key, value in batch.items()})
            actions = action.new_zeros(len(skill), action.shape[-1]) if actions is None else actions
            actions[rows] = action
        return actions
