"""Policies as the robot sees them: an observation in, a controller command out.

Trained policies (BC, BC-RNN, ...) are checkpoints that ``roboreel.learn`` loads (this package
may not import it); the fixed policies here need no training and drive the same path.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..schemas.command import SPACES, Command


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
    """``zero`` or ``constant:v1,...,vN,gripper`` (``ee_delta`` values); trained checkpoints are loaded by
    ``roboreel.learn.evaluate.policy_from``, which falls back on this."""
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
        f"policy {spec!r} is not a directory (a run of `reel train` or one of its checkpoints), zero, or "
        "constant:dx,dy,dz,droll,dpitch,dyaw,gripper"
    )
