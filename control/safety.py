"""The last check between any command and the robot (ARCHITECTURE.md section 5).

Policies, teleop devices, replayed logs and any Zenoh client reach the robot through here.
``check`` rejects what no clamp can make sense of: NaN or inf anywhere, an ``ee_pose``
quaternion whose norm is far from 1 (zero or huge: normalising it would divide by zero or
overflow, and PLACO's QP returns NaN), a joint target far outside the joint's range (a unit
mistake, degrees for radians). Everything finite that passes is clamped: per-step limits,
the workspace box and, after IK, the joint limits. A rejected command is never applied (the
robot holds its last target). What was done is counted so the episode can report it.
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
    # Beyond these a command is rejected, not clamped: see the module docstring.
    joint_reject: float = 0.5  # radians a joint_position target may lie outside its joint's range
    quaternion_norm: tuple[float, float] = (0.5, 2.0)  # an ee_pose quaternion's norm; normalised within
    quaternion_tolerance: float = 1e-3  # a norm this far from 1 is counted as clamped (float32 noise is not)


#: A command's outcomes beside rejection (whose causes are below).
APPLIED, CLAMPED = "applied", "clamped"
#: Why the filter (or the solver behind it) rejected a command.
NON_FINITE, OUT_OF_RANGE, SOLVER_FAILURE = "non-finite", "out of range", "solver failure"


@dataclass(frozen=True, slots=True)
class Verdict:
    """What became of one command: ``outcome`` is APPLIED, CLAMPED or the cause of its rejection (``why`` says
    more). True when the robot took it."""

    outcome: str
    why: str = ""

    def __bool__(self) -> bool:
        return self.outcome in (APPLIED, CLAMPED)


#: The two verdicts of every accepted command, made once (the controller returns one per policy step).
TAKEN = {False: Verdict(APPLIED), True: Verdict(CLAMPED)}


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
    """A command that must not reach the robot; the robot holds its last target. ``cause``: one of NON_FINITE,
    OUT_OF_RANGE, SOLVER_FAILURE."""

    def __init__(self, cause: str, why: str) -> None:
        super().__init__(why)
        self.cause = cause


class SafetyFilter:
    def __init__(self, limits: SafetyLimits | None = None) -> None:
        self.limits = limits or SafetyLimits()
        self.report = SafetyReport()
        # Bounds as Python floats: see _clamp.
        self._box_min = [float(v) for v in self.limits.workspace_min]
        self._box_max = [float(v) for v in self.limits.workspace_max]
        self._joint_min = (panda.LOWER + self.limits.joint_margin).tolist()
        self._joint_max = (panda.UPPER - self.limits.joint_margin).tolist()
        reach = self.limits.joint_reject
        self._joint_range = list(zip(panda.LOWER.tolist(), panda.UPPER.tolist(), strict=True))
        self._joint_sane = [(lo - reach, hi + reach) for lo, hi in self._joint_range]

    def check(self, space: str, values: list[float], gripper: float) -> None:
        """Raise CommandRejected for a command no clamp can make safe (see the module docstring). Counts nothing
        and reads only the limits, so any thread may ask (the robot node checks commands as they arrive)."""
        # A NaN or inf poisons the sum, and so do huge finite values that overflow it (told apart inside); Python's
        # sum of a short list is cheaper than numpy's.
        if not math.isfinite(sum(values) + gripper) and not all(map(math.isfinite, (*values, gripper))):
            raise CommandRejected(NON_FINITE, f"{space} has NaN or inf: values={values} gripper={gripper}")
        if space == "ee_pose":
            norm = math.hypot(*values[3:7])  # scaled inside: inf only past the largest float, out of range too
            low, high = self.limits.quaternion_norm
            if not low <= norm <= high:
                raise CommandRejected(
                    OUT_OF_RANGE,
                    f"ee_pose quaternion (w, x, y, z) {values[3:7]} has norm {norm:.3g}; send a unit quaternion",
                )
        elif space == "joint_position":
            for i, (v, (lo, hi)) in enumerate(zip(values, self._joint_sane, strict=True)):
                if not lo <= v <= hi:
                    low, high = self._joint_range[i]
                    raise CommandRejected(
                        OUT_OF_RANGE,
                        f"joint_position target {v:.4g} rad for joint {i + 1} is far outside its range "
                        f"[{low:.4g}, {high:.4g}]; joint targets are radians",
                    )

    def reject(self, exc: CommandRejected) -> Verdict:
        """Count a rejection; the verdict the controller returns for it."""
        self.report.count(exc.cause, rejected=True)
        return Verdict(exc.cause, str(exc))

    def quaternion(self, wxyz: list[float]) -> list[float]:
        """A checked quaternion, counted as clamped when it was not unit (it is normalised where it is used)."""
        if abs(math.hypot(*wxyz) - 1.0) > self.limits.quaternion_tolerance:
            self.report.count("quaternion norm", rejected=False)
        return wxyz

    def clamp_delta(self, translation: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Limit one step's translation (m) and rotation vector (rad) by their norms."""
        out = []
        for vec, bound, reason in (
            (translation, self.limits.max_translation, "translation step"),
            (rotation, self.limits.max_rotation, "rotation step"),
        ):
            if math.hypot(*vec.tolist()) > bound:
                self.report.count(reason, rejected=False)
                unit = vec / np.max(np.abs(vec))  # scaled first: the norm of huge finite values overflows
                vec = unit * (bound / math.hypot(*unit.tolist()))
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
