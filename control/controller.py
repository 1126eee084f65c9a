"""From an action in a named space to joint torques (ARCHITECTURE.md section 5).

At the policy rate, a task-space command (``ee_delta`` or ``ee_pose``) becomes joint
targets through one PLACO IK solve from the measured joints; ``joint_position`` commands
skip IK. At the physics rate, MuJoCo's impedance servos (deoxys' gains, gravity
compensated, see ``world.robot``) track those targets. Everything passes the safety
filter first, and a solve that fails anyway (PLACO raises, or returns NaN) rejects the
command: the robot holds its target.
"""

from __future__ import annotations

import math

import numpy as np

from ..schemas.builders import quat_to_matrix
from ..schemas.command import Command
from . import panda
from .panda import PandaKinematics
from .safety import SOLVER_FAILURE, TAKEN, CommandRejected, SafetyFilter, Verdict


def rotvec_to_matrix(rotvec: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: rotation vector (axis * angle) to a 3x3 matrix."""
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.eye(3)
    k = rotvec / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


class JointImpedanceController:
    """Turns commands into the joint targets the impedance servos track."""

    def __init__(self, safety: SafetyFilter | None = None, *, binary_gripper: bool = False) -> None:
        self.kinematics = PandaKinematics()
        self.safety = safety or SafetyFilter()
        self.binary_gripper = binary_gripper
        self.joint_target = panda.HOME.copy()
        self.finger_target = panda.FINGER_OPEN
        self._target = np.eye(4)  # the TCP target, rewritten each step (PLACO copies it)

    def reset(self, q: np.ndarray) -> None:
        self.joint_target = np.array(q, dtype=float)
        self.finger_target = panda.FINGER_OPEN

    def tcp_pose(self, q: np.ndarray) -> np.ndarray:
        self.kinematics.set_joints(q)
        return self.kinematics.tcp_pose()

    def command(self, cmd: Command, q: np.ndarray) -> Verdict:
        """Set new targets from ``cmd`` at measured joints ``q``; the verdict is false (and the targets are kept)
        when the safety filter or the solver rejected it."""
        values = np.asarray(cmd.values, dtype=float)
        clamped = self.safety.report.clamped
        try:
            self.safety.check(cmd.space, values.tolist(), cmd.gripper)
            if cmd.space == "joint_position":
                target = self.safety.clamp_joint_step(values, q, self.kinematics.settings.dt)
            else:
                target = self._solve(cmd.space, values, q)
        except CommandRejected as exc:
            return self.safety.reject(exc)
        self.joint_target = self.safety.clamp_joints(target)
        grip = self.safety.gripper(cmd.gripper)
        if self.binary_gripper:
            grip = 1.0 if grip > 0 else -1.0
        closing = (grip + 1.0) / 2.0  # 0 open .. 1 closed
        self.finger_target = panda.FINGER_OPEN + closing * (panda.FINGER_SQUEEZE - panda.FINGER_OPEN)
        return TAKEN[self.safety.report.clamped > clamped]

    def _solve(self, space: str, values: np.ndarray, q: np.ndarray) -> np.ndarray:
        """One IK solve toward the command's TCP target from ``q``; CommandRejected when PLACO fails."""
        self.kinematics.set_joints(q)
        try:
            target = self.kinematics.solve_from_current(self._tcp_target(space, values))
        except RuntimeError as exc:  # PLACO's QPError
            raise CommandRejected(SOLVER_FAILURE, f"IK failed for {space} {values.tolist()}: {exc}") from exc
        if not math.isfinite(sum(target.tolist())):
            raise CommandRejected(SOLVER_FAILURE, f"IK returned {target.tolist()} for {space} {values.tolist()}")
        return target

    def _tcp_target(self, space: str, values: np.ndarray) -> np.ndarray:
        """The 4x4 TCP target; the kinematics already hold the measured joints."""
        target = self._target
        if space == "ee_delta":
            current = self.kinematics.tcp_pose()
            translation, rotation = self.safety.clamp_delta(values[:3], values[3:6])
            target[:3, 3] = current[:3, 3] + translation
            target[:3, :3] = rotvec_to_matrix(rotation) @ current[:3, :3]
        else:  # ee_pose: x, y, z, qw, qx, qy, qz in the base frame
            target[:3, 3] = values[:3]
            target[:3, :3] = quat_to_matrix(self.safety.quaternion(values[3:7].tolist()))
        target[:3, 3] = self.safety.clamp_position(target[:3, 3])
        return target
