"""Policies as the robot loop sees them: the robot's latest messages in, a command out.

A policy acts on what the robot published for one observation (``<robot>/<stream>`` ->
message, all of the observation's stamp), never on the simulator's internals, so the same
policy drives a simulated robot in this process, a ``reel robot`` elsewhere, or a real one.
Trained policies are checkpoints that ``roboreel.learn`` turns into this protocol (this
package may not import it); the fixed policies here need no training and drive the same path.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from google.protobuf.message import Message

from ..schemas.command import SPACES, Command
from ..schemas.errors import RoboreelError

#: The robot's latest message per stream (``joint_states``, ``ee_pose``, ``cameras/agentview/rgb/compressed``, ...).
Observation = Mapping[str, Message]


class PolicyError(RoboreelError, ValueError):
    """A policy that cannot be loaded as named; the message lists what a name may be."""


@dataclass(frozen=True)
class Decision:
    """What a policy does at one observation, and what led to it (published in ``<robot>/policy_output``)."""

    command: Command
    skill_index: int = -1  # the active skill of a hierarchical policy; -1 when not applicable
    subgoal: np.ndarray | None = None


class Policy(Protocol):
    """A policy may also define ``prepare_next()``: the policy node calls it once each answer is published, so
    work that does not need the next observation is done while the robot steps, not while it waits."""

    def reset(self, language: str = "") -> None:
        """A new episode of the task described by ``language`` begins."""

    def act(self, observation: Observation) -> Decision: ...


@dataclass
class ConstantPolicy:
    """Always the same command: ``zero`` holds the arm where it is with the gripper open."""

    space: str = "ee_delta"
    values: np.ndarray = field(default_factory=lambda: np.zeros(6))
    gripper: float = -1.0

    def reset(self, language: str = "") -> None:
        pass

    def act(self, observation: Observation) -> Decision:
        return Decision(Command(self.space, np.array(self.values, dtype=float), self.gripper))


def load_policy(spec: str) -> Policy:
    """``zero`` or ``constant:v1,...,vN,gripper`` (``ee_delta`` values); trained checkpoints are loaded by
    ``roboreel.learn.robot_policy.policy_from``, which falls back on this."""
    if spec == "zero":
        return ConstantPolicy()
    if spec.startswith("constant:"):
        try:
            numbers = [float(v) for v in spec.removeprefix("constant:").split(",")]
        except ValueError as exc:
            raise PolicyError(f"policy {spec!r}: constant:v1,...,vN,gripper takes numbers ({exc})") from exc
        expected = SPACES["ee_delta"] + 1
        if len(numbers) != expected:
            got = len(numbers)
            raise PolicyError(f"policy {spec!r}: ee_delta takes {expected - 1} values and a gripper, got {got}")
        return ConstantPolicy("ee_delta", np.array(numbers[:-1]), numbers[-1])
    raise PolicyError(
        f"policy {spec!r} is not a directory (a run of `reel train` or one of its checkpoints), zero, or "
        "constant:dx,dy,dz,droll,dpitch,dyaw,gripper"
    )
