"""Policies as the robot sees them: an observation in, a controller command out.

Trained policies (BC, BC-RNN, ...) arrive with the learning package, as checkpoints loaded
from a directory; until then the debugger and the tests drive the same path with the
fixed policies here, which need no training.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .controller import SPACES, Command


class Policy(Protocol):
    """Decides the next command from an observation (``PandaEnv.observe()``'s dictionary)."""

    def reset(self) -> None: ...

    def act(self, observation: dict[str, np.ndarray]) -> Command: ...


@dataclass
class ConstantPolicy:
    """Always the same command: ``zero`` holds the arm where it is with the gripper open."""

    space: str = "ee_delta"
    values: np.ndarray = field(default_factory=lambda: np.zeros(6))
    gripper: float = -1.0

    def reset(self) -> None:
        pass

    def act(self, observation: dict[str, np.ndarray]) -> Command:
        return Command(self.space, np.array(self.values, dtype=float), self.gripper)


def load_policy(spec: str) -> Policy:
    """``zero``, ``constant:v1,...,vN,gripper`` (``ee_delta`` values), or a checkpoint directory."""
    if spec == "zero":
        return ConstantPolicy()
    if spec.startswith("constant:"):
        try:
            numbers = [float(v) for v in spec.removeprefix("constant:").split(",")]
        except ValueError as exc:
            raise ValueError(f"policy {spec!r}: constant:v1,...,vN,gripper takes numbers ({exc})") from exc
        expected = SPACES["ee_delta"] + 1
        if len(numbers) != expected:
            raise ValueError(f"policy {spec!r}: ee_delta takes {expected - 1} values and a gripper, got {len(numbers)}")
        return ConstantPolicy("ee_delta", np.array(numbers[:-1]), numbers[-1])
    raise ValueError(
        f"policy {spec!r}: no trained-policy loader is installed yet (checkpoints come with the learning "
        "package); use zero or constant:dx,dy,dz,droll,dpitch,dyaw,gripper"
    )
