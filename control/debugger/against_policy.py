"""A policy on the recorded observations: its action beside the recorded one at every step.

The policy is asked what it would do at each recorded action's observation, from the
messages the robot had published by then (``replay.observations``): the observation it
would have had live, with no simulator involved.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ...replay.episode_reader import EpisodeReader
from ...replay.observations import observations_at, robot_streams
from ..policy import Policy, PolicyError
from ..policy_node import NOT_OBSERVED
from .recorded import RecordedRun


@dataclass(frozen=True)
class ActionComparison:
    step: int
    stamp: int
    space: str
    recorded: np.ndarray  # the action's values, then the gripper
    predicted: np.ndarray
    skill_index: int = -1  # the skill a hierarchical policy answered with; -1 for the others

    @property
    def error(self) -> float:
        """Euclidean distance between the two (the gripper included)."""
        return float(np.linalg.norm(self.predicted - self.recorded))


def compare_policy(run: RecordedRun, policy: Policy, progress: Callable[[int], None] = lambda n: None):
    """For each step with a recorded action: the policy's answer to the observation that action answered. The
    policy sees the recorded run, never its own consequences (``--branch`` for that)."""
    steps = [(index, step) for index, step in enumerate(run.steps) if step.actions]
    language = run.metadata.language_instruction if run.metadata else run.task.language
    policy.reset(language)
    out = []
    with EpisodeReader(run.path) as reader:
        streams = [s for s in robot_streams(reader, run.robot) if s not in NOT_OBSERVED]
        stamps = np.array([step.stamp for _, step in steps], dtype=np.int64)
        for (index, step), observation in zip(steps, observations_at(reader, run.robot, streams, stamps), strict=True):
            decision = policy.act(observation)
            command = decision.command
            recorded = step.actions[-1]
            if command.space != recorded.space:
                raise PolicyError(
                    f"{run.path}: step {index} recorded a {recorded.space} action, the policy answers {command.space}"
                )
            out.append(ActionComparison(index, step.stamp, recorded.space, np.append(recorded.values, recorded.gripper),
                                        np.append(command.values, command.gripper), decision.skill_index))  # fmt: skip
            progress(1)
    return out
