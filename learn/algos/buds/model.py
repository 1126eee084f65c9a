"""BUDS: one goal-conditioned policy per skill and a meta-controller that picks the skill and its subgoal.

Trained on segments (``data.skills``: a ``reel discover`` run's id, or the expert's phases),
everything in one module with one optimizer, as the trainer wants: each batch's rows train the
policy of their own skill (``skill.SkillPolicy``; each skill's loss weighted by its share of
the batch, so the sum is the batch's mean) and the meta-controller (``meta.MetaController``)
on every row. The dissertation trains the skills first and the controller after, on the
skills' frozen subgoal encoders; here the controller's target omega is detached, which keeps
the skills' training as it would be alone, and the controller's target moves only while the
skills still learn.

Acting (``hbc.actor.PlanningActor``), every ``meta_every`` steps the controller classifies the
skill (the most likely among those the run was trained on, ``hbc.seen.SeenSkills``) and decodes
its omega with z ~ N(0, I), and that skill's policy acts on the window with omega.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import nn

from ...errors import ConfigError
from ...registry import Shapes
from ..hbc.model import Plan
from ..hbc.seen import SeenSkills
from .config import BUDSConfig
from .meta import MetaController
from .skill import OMEGA, SkillPolicy


class BUDSPolicy(nn.Module):
    def __init__(self, shapes: Shapes, config: BUDSConfig) -> None:
        super().__init__()
        if not shapes.skills:
            raise ConfigError("buds learns from segments: set data.skills to a `reel discover` run's id (or to "
                              "expert, the scripted expert's phases)", "data.skills")  # fmt: skip
        self.config = config
        self.subgoal_dim = sum(shapes.low_dims.values())  # every low-dim observation of the subgoal's state
        slots = self.slots(shapes)
        self.skills = nn.ModuleList(SkillPolicy(self.skill_shapes(shapes), config, self.subgoal_dim)
                                    for _ in range(slots))  # fmt: skip
        self.instructions = shapes.instructions
        planned = dataclasses.replace(shapes, skills=slots)
        self.metas = nn.ModuleList(MetaController(planned, config) for _ in range(self.controllers(shapes)))
        self.seen = SeenSkills(slots)

    def slots(self, shapes: Shapes) -> int:
        """How many skills the model has a policy and a logit for: the data's."""
        return shapes.skills

    def skill_shapes(self, shapes: Shapes) -> Shapes:
        """What a skill's policy sees: everything the data has."""
        return shapes

    def controllers(self, shapes: Shapes) -> int:
        """A meta-controller per task (its instruction), the skills shared: BUDS's multitask Train(Multi)."""
        return max(1, len(shapes.instructions))

    def open_skills(self) -> torch.Tensor | None:
        """Which skills the meta-controller may pick (K,), or None for every one."""
        return None

    def forward(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        skill = batch["skill"].long()
        self.seen.note(skill)
        action = torch.zeros(())
        goal = torch.zeros(len(skill), self.config.goal_latent)  # each row's omega, the controller's target
        for k in skill.unique().tolist():
            rows = skill == k
            policy = self.skills[k]
            part = _rows(batch, rows)
            if not self.trains(k):  # a skill left as it is: its omega is only the controller's target
                with torch.no_grad():
                    goal[rows] = policy.omega(part["subgoal"])
                continue
            part[OMEGA] = policy.omega(part["subgoal"])
            goal[rows] = part[OMEGA].detach()
            action = action + policy.loss(part) * rows.float().mean()
        meta = self._meta_losses(batch, skill, goal)
        c = self.config
        loss = action + c.skill_weight * meta["skill_loss"] + c.subgoal_weight * meta["subgoal_loss"]
        return {"loss": loss + c.kl_weight * meta["kl"], "action_loss": action, **meta}

    def trains(self, skill: int) -> bool:
        """Whether ``skill``'s policy learns from its rows (BUDS's all do; a lifelong learner freezes some)."""
        return True

    def _meta_losses(self, batch: dict[str, torch.Tensor], skill: torch.Tensor, goal: torch.Tensor) -> dict:
        """Each task's meta-controller's ELBO terms on its rows, weighted by their share of the batch."""
        several = len(self.metas) > 1 and "instruction" in batch
        task = batch["instruction"].long() if several else torch.zeros_like(skill)
        total: dict[str, torch.Tensor] = {}
        for k in task.unique().tolist():
            rows = task == k
            for name, value in self.metas[k](_rows(batch, rows), skill[rows], goal[rows], self.open_skills()).items():
                total[name] = total.get(name, 0.0) + value * rows.float().mean()
        return total

    def instruction_of(self, language: str) -> int:
        """The meta-controller of the task ``language`` describes (the only one, whatever it says, for one task)."""
        if len(self.metas) == 1:
            return 0
        if language not in self.instructions:
            known = "; ".join(repr(g) for g in self.instructions)
            raise ConfigError(f"this policy has a meta-controller for each of {len(self.instructions)} tasks and "
                              f"{language!r} is none of them; give one of: {known}")  # fmt: skip
        return self.instructions.index(language)

    @torch.no_grad()
    def plan(self, batch: dict[str, torch.Tensor], generator: torch.Generator | None = None) -> Plan:
        """The skill (among those trained on) and omega the task's meta-controller (``batch["instruction"]``, the
        first without) decodes for the window's last step."""
        task = int(batch["instruction"][0]) if "instruction" in batch else 0
        open = self.open_skills()

        def pick(logits: torch.Tensor) -> torch.Tensor:
            return self.seen.pick(logits if open is None else logits.masked_fill(~open, float("-inf")))

        skill, omega = self.metas[task].plan(batch, pick, generator)
        return Plan(skill, omega, OMEGA)

    @torch.no_grad()
    def act(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """Each row's action from the policy of its skill (``batch["skill"]``), toward its omega."""
        skill = batch["skill"].long()
        actions = None
        for k in skill.unique().tolist():
            rows = skill == k
            action = self.skills[k].act(_rows(batch, rows))
            actions = action.new_zeros(len(skill), action.shape[-1]) if actions is None else actions
            actions[rows] = action
        return actions


def _rows(batch: dict[str, torch.Tensor], rows: torch.Tensor) -> dict[str, torch.Tensor]:
    """The batch's ``rows`` (a mask): one skill's or one task's share."""
    return {key: value[rows] for key, value in batch.items()}
