"""From an action in a named space to joint torques (DESIGN.md section 5).

At the policy rate, a task-space command (``ee_delta`` or ``ee_pose``) becomes joint
targets through one PLACO IK solve from the measured joints; ``joint_position`` commands
skip IK. At the physics rate, MuJoCo's impedance servos (deoxys' gains, gravity
compensated, see ``world.robot``) track those targets. Everything passes the safety
filter first.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from . import panda
from .panda import PandaKinematics
from .safety import CommandRejected, SafetyFilter

SPACES = {"ee_delta": 6, "ee_pose": 7, "joint_position": 7}


@dataclass(frozen=True)
class Command:
    """An action as the controller takes it: ``values`` in ``space`` plus a gripper in [-1, 1] (1 closes)."""

    space: str
    values: np.ndarray
    gripper: float

    def __post_init__(self) -> None:
        expected = SPACES.get(self.space)
        if expected is None:
            raise ValueError(f"unknown action space {self.space!r}; known: {', '.join(SPACES)}")
        if np.shape(self.values) != (expected,):
            raise ValueError(f"{self.space} takes {expected} values, got shape {np.shape(self.values)}")


def rotation_matrix(rotvec: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: rotation vector (axis * angle) to a 3x3 matrix."""
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.eye(3)
    k = rotvec / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(w, x, y, z) to a 3x3 rotation matrix; the quaternion need not be normalised."""
    unit = np.array(q, dtype=float)
    mujoco.mju_normalize4(unit)  # a tenth of numpy's norm and division on four numbers
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, unit)
    return mat.reshape(3, 3)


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

    def command(self, cmd: Command, q: np.ndarray) -> bool:
        """Set new targets from ``cmd`` at measured joints ``q``; False if the safety filter rejected it."""
        values = np.asarray(cmd.values, dtype=float)
        try:
            self.safety.check_finite(values, cmd.gripper)
        except CommandRejected:
            return False
        if cmd.space == "joint_position":
            target = self.safety.clamp_joint_step(values, q, self.kinematics.settings.dt)
        else:
            self.kinematics.set_joints(q)
            target = self.kinematics.solve_from_current(self._tcp_target(cmd.space, values))
        self.joint_target = self.safety.clamp_joints(target)
        grip = self.safety.gripper(cmd.gripper)
        if self.binary_gripper:
            grip = 1.0 if grip > 0 else -1.0
        closing = (grip + 1.0) / 2.0  # 0 open .. 1 closed
        self.finger_target = panda.FINGER_OPEN + closing * (panda.FINGER_SQUEEZE - panda.FINGER_OPEN)
        return True

    def _tcp_target(self, space: str, values: np.ndarray) -> np.ndarray:
        """The 4x4 TCP target; the kinematics already hold the measured joints."""
        target = self._target
        if space == "ee_delta":
            current = self.kinematics.tcp_pose()
            translation, rotation = self.safety.clamp_delta(values[:3], values[3:6])
            target[:3, 3] = current[:3, 3] + translation
            target[:3, :3] = rotation_matrix(rotation) @ current[:3, :3]
        else:  # ee_pose: x, y, z, qw, qx, qy, qz in the base frame
            target[:3, 3] = values[:3]
            target[:3, :3] = quat_to_matrix(values[3:7])
        target[:3, 3] = self.safety.clamp_position(target[:3, 3])
        return target
