"""The last check between any command and the robot (ARCHITECTURE.md section 5).

Policies, teleop devices and replayed logs all reach the robot through here. A command
with NaN or inf is rejected outright (and counted: it is never applied, the robot holds
its last target); a finite one is clamped to per-step limits, to the workspace box and,
after IK, to the joint limits. What was done is counted so the episode can report it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from roboreel.schemas.errors import RoboreelError

from . import panda


@dataclass(frozen=True)
class SafetyLimits:
    max_translation: float = 0.05  # metres per policy step (1 m/s at 20 Hz)
    max_rotation: float = 0.5  # radians per policy step
    # TCP workspace in the robot base frame (the base sits on the table top, so z = 0 is the table).
    workspace_min: tuple[float, float, float] = (0.15, -0.6, 0.0)
    workspace_max: tuple[float, float, float] = (0.95, 0.6, 0.75)
    joint_margin: float = 0.02  # radians kept from each joint limit


@dataclass
class SafetyReport:
    rejected: int = 0
    clamped: int = 0
    reasons: dict[str, int] = field(default_factory=dict)

    def count(self, reason: str, rejected: bool) -> None:
        if rejected:
            self.rejected += 1
        else:
            self.clamped += 1
        self.reasons[reason] = self.reasons.get(reason, 0) + 1


class CommandRejected(RoboreelError, ValueError):
    """A command that must not reach the robot; the robot holds its last target."""


class SafetyFilter:
    def __init__(self, limits: SafetyLimits | None = None) -> None:
        self.limits = limits or SafetyLimits()
        self.report = SafetyReport()
        # Bounds as Python floats: see _clamp.
        self._box_min = [float(v) for v in self.limits.workspace_min]
        self._box_max = [float(v) for v in self.limits.workspace_max]
        self._joint_min = (panda.LOWER + self.limits.joint_margin).tolist()
        self._joint_max = (panda.UPPER - self.limits.joint_margin).tolist()

    def check_finite(self, values: np.ndarray, gripper: float) -> None:
        # A NaN or inf poisons the sum; Python's sum of a short list is cheaper than numpy's.
        if not (math.isfinite(sum(values.tolist())) and math.isfinite(gripper)):
            self.report.count("non-finite value", rejected=True)
            raise CommandRejected(f"command has NaN or inf: values={values.tolist()} gripper={gripper}")

    def clamp_delta(self, translation: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Limit one step's translation (m) and rotation vector (rad) by their norms."""
        out = []
        for vec, bound, reason in (
            (translation, self.limits.max_translation, "translation step"),
            (rotation, self.limits.max_rotation, "rotation step"),
        ):
            norm = float(np.linalg.norm(vec))
            if norm > bound:
                self.report.count(reason, rejected=False)
                vec = vec * (bound / norm)
            out.append(vec)
        return out[0], out[1]

    def clamp_position(self, position: np.ndarray) -> np.ndarray:
        return self._clamp(position, self._box_min, self._box_max, "workspace box")

    def clamp_joints(self, q: np.ndarray) -> np.ndarray:
        return self._clamp(q, self._joint_min, self._joint_max, "joint limits")

    def clamp_joint_step(self, target: np.ndarray, q: np.ndarray, dt: float) -> np.ndarray:
        """Joint targets no farther from ``q`` than the joints' velocity limits allow in ``dt`` (IK obeys
        these itself; joint-space commands bypass IK, so they are held to them here)."""
        reach = panda.VELOCITY * dt
        return q + self._clamp(target - q, (-reach).tolist(), reach.tolist(), "joint velocity")

    def _clamp(self, value: np.ndarray, lower: list[float], upper: list[float], reason: str) -> np.ndarray:
        # This runs on every policy step, and on 3- or 7-element arrays each numpy call costs about a microsecond
        # (np.clip several): the usual in-range case is decided in a plain loop over Python floats.
        for v, lo, hi in zip(value.tolist(), lower, upper, strict=True):
            if not lo <= v <= hi:
                self.report.count(reason, rejected=False)
                return np.minimum(np.maximum(value, lower), upper)
        return value

    def gripper(self, value: float) -> float:
        if not -1.0 <= value <= 1.0:
            self.report.count("gripper range", rejected=False)
            return min(max(value, -1.0), 1.0)
        return float(value)
