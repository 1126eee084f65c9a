"""HBC acting: the planner picks a skill and a subgoal every ``meta_every`` steps (4 Hz at 20 Hz), the low level acts
every step toward the subgoal; each step reports the skill and subgoal it acted on (``PolicyOutput``)."""

from __future__ import annotations

import numpy as np
import torch

from ...acting import PolicyStep
from ..bc.actor import WindowActor


class PlanningActor(WindowActor):
    def __init__(self, checkpoint) -> None:
        super().__init__(checkpoint)
        self.every = checkpoint.config.model.meta_every
        self._plan: tuple[torch.Tensor, torch.Tensor] | None = None
        self._steps = 0

    def reset(self, language: str = "") -> None:
        super().reset(language)
        self._plan, self._steps = None, 0

    @torch.no_grad()
    def act(self, frame: dict[str, np.ndarray]) -> PolicyStep:
        batch = self._window(frame)
        if self._plan is None or self._steps % self.every == 0:
            self._plan = self.checkpoint.model.plan(batch)
        skill, subgoal = self._plan
        batch["subgoal"] = subgoal
        self._steps += 1
        return PolicyStep(self._action(batch), int(skill[0]), subgoal[0].numpy().astype(np.float32))
