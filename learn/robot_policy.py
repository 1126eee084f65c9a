"""A trained actor as the robot loop's policy: the robot's messages in, a command out.

The observation comes from ``data.observation.observation_frame``, the function training
built every sample with; the actor (``learn.acting``, any registered algorithm) turns it
into an action, and the action into the ``Command`` the robot takes, with the skill and
subgoal the actor reports (published in ``<robot>/policy_output``). An actor that can work
ahead of the next frame (``prepare_next``, BC-RNN's) is asked to once the answer is sent.
The skills a hierarchical actor ran in the episode so far are kept in order (``skills_run``),
so an evaluation can say how far each rollout got, skill by skill.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from roboreel.control.policy import Decision, Observation, Policy, load_policy
from roboreel.schemas.command import Command

from .acting import Actor, load_actor
from .data.observation import observation_frame


class ActorPolicy:
    def __init__(self, actor: Actor) -> None:
        self.actor = actor
        self.spec = actor.spec
        self._prepare = getattr(actor, "prepare_next", None)
        self.skills_run: list[int] = []  # the skills this episode ran, in order, each stretch once; [] for flat ones

    def reset(self, language: str = "") -> None:
        self.actor.reset(language)
        self.skills_run = []

    def act(self, observation: Observation) -> Decision:
        step = self.actor.act(observation_frame(self.spec, observation))
        if step.skill_index >= 0 and self.skills_run[-1:] != [step.skill_index]:
            self.skills_run.append(step.skill_index)
        action = np.asarray(step.action, dtype=float)
        command = Command(self.actor.action_space, action[:-1], float(np.clip(action[-1], -1, 1)))
        return Decision(command, step.skill_index, step.subgoal)

    def prepare_next(self) -> None:
        if self._prepare is not None:
            self._prepare()


def policy_from(spec: str | Path) -> Policy:
    """A policy by name: a training run or checkpoint directory, else what ``control.policy.load_policy`` knows."""
    if Path(spec).is_dir():
        return ActorPolicy(load_actor(spec))
    return load_policy(str(spec))
