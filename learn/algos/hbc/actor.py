"""Hierarchical acting (HBC, BUDS): the planner picks a skill and a subgoal every ``meta_every`` steps (4 Hz at
20 Hz), the low level acts every step toward it; each step reports the skill and subgoal it acted on
(``PolicyOutput``).

A planner that samples (BUDS's meta-controller draws z ~ N(0, I)) draws from the actor's own
generator, seeded at every ``reset``: an episode acts the same however often it is replayed,
and two actors loaded from one checkpoint act alike.
"""

from __future__ import annotations

import numpy as np
import torch

from ...acting import PolicyStep
from ..bc.actor import WindowActor
from .model import Plan

#: The seed of the planner's draws at the start of every episode.
PLAN_SEED = 0


class PlanningActor(WindowActor):
    def __init__(self, checkpoint) -> None:
        super().__init__(checkpoint)
        self.every = checkpoint.config.model.meta_every
        self._plan: Plan | None = None
        self._steps = 0
        self._draws = torch.Generator().manual_seed(PLAN_SEED)
        self._task = torch.zeros(1, dtype=torch.long)  # which of a multitask planner's tasks this episode is

    def reset(self, language: str = "") -> None:
        super().reset(language)
        self._plan, self._steps = None, 0
        self._draws.manual_seed(PLAN_SEED)
        instruction_of = getattr(self.checkpoint.model, "instruction_of", None)
        self._task = torch.tensor([instruction_of(language) if instruction_of is not None else 0])

    @torch.no_grad()
    def act(self, frame: dict[str, np.ndarray]) -> PolicyStep:
        batch = self._window(frame)
        batch["instruction"] = self._task
        if self._plan is None or self._steps % self.every == 0:
            self._plan = self.checkpoint.model.plan(batch, self._draws)
        batch.update(self._plan.inputs())
        self._steps += 1
        return PolicyStep(
            self._action(batch), int(self._plan.skill[0]), self._plan.subgoal[0].numpy().astype(np.float32)
        )
