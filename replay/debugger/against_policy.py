"""A policy on the recorded observations: its action beside the recorded one at every step."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from roboreel.control.policy import Policy

from .recorded import RecordedRun


@dataclass(frozen=True)
class ActionComparison:
    step: int
    stamp: int
    space: str
    recorded: np.ndarray  # the action's values, then the gripper
    predicted: np.ndarray

    @property
    def error(self) -> float:
        """Euclidean distance between the two (the gripper included)."""
        return float(np.linalg.norm(self.predicted - self.recorded))


def compare_policy(run: RecordedRun, policy: Policy, progress: Callable[[int], None] = lambda n: None):
    """For each step with a recorded action: restore the recorded state, observe it as the robot did, ask the
    policy. The policy sees the recorded run, never its own consequences (``--branch`` for that)."""
    env = run.make_env()
    policy.reset()
    out = []
    try:
        for index, step in enumerate(run.steps):
            if not step.actions:
                continue
            env.set_state(step.state)
            command = policy.act(env.observe())
            recorded = step.actions[-1]
            if command.space != recorded.space:
                raise ValueError(
                    f"{run.path}: step {index} recorded a {recorded.space} action, the policy answers {command.space}"
                )
            out.append(
                ActionComparison(
                    index,
                    step.stamp,
                    recorded.space,
                    np.append(recorded.values, recorded.gripper),
                    np.append(command.values, command.gripper),
                )
            )
            progress(1)
        return out
    finally:
        env.close()
