"""The Panda as MuJoCo bodies: the example-robot-data URDF, torque motors and a gripper.

The arm gets one torque motor per joint (gain 1, saturated at the joint's effort limit)
because the joint-impedance law runs in our controller, where it can be logged and
replayed; the gripper is a position servo on finger 1 with finger 2 tied to it by a
joint equality (URDF's mimic, which MuJoCo does not import).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .. import panda
from ..assets import panda as panda_description

PREFIX = "robot/"
GRIPPER_KP = 1000.0
GRIPPER_KV = 50.0
GRIPPER_FORCE = 70.0  # newtons, the Panda hand's continuous force


@dataclass(frozen=True)
class RobotNames:
    """Names of the robot's elements in the compiled scene."""

    prefix: str = PREFIX

    @property
    def arm_joints(self) -> list[str]:
        return [self.prefix + j for j in panda.ARM_JOINTS]

    @property
    def finger_joints(self) -> list[str]:
        return [self.prefix + j for j in panda.FINGER_JOINTS]

    @property
    def base_body(self) -> str:
        return self.prefix + "panda_link0"

    @property
    def hand_body(self) -> str:
        return self.prefix + "panda_hand"

    @property
    def tcp_body(self) -> str:
        return self.prefix + panda.TCP_FRAME

    @property
    def arm_actuators(self) -> list[str]:
        return [j + "_motor" for j in self.arm_joints]

    @property
    def gripper_actuator(self) -> str:
        return self.prefix + "gripper"


def add_panda(scene: mujoco.MjSpec, base_pos: tuple[float, float, float], names: RobotNames = RobotNames()) -> None:
    """Attach the Panda at ``base_pos`` (facing +x), with its actuators."""
    robot = mujoco.MjSpec.from_string(panda_description().mujoco_urdf())
    frame = scene.worldbody.add_frame(pos=list(base_pos))
    scene.attach(robot, frame=frame, prefix=names.prefix)
    for joint, actuator, effort in zip(names.arm_joints, names.arm_actuators, panda.EFFORT, strict=True):
        motor = scene.add_actuator(name=actuator, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        motor.gainprm[0] = 1.0
        motor.ctrlrange = [-effort, effort]
        motor.ctrllimited = True
    finger1, finger2 = names.finger_joints
    grip = scene.add_actuator(name=names.gripper_actuator, target=finger1, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    grip.gainprm[0] = GRIPPER_KP
    grip.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    grip.biasprm[1] = -GRIPPER_KP
    grip.biasprm[2] = -GRIPPER_KV
    grip.ctrlrange = [0.0, panda.FINGER_OPEN]
    grip.ctrllimited = True
    grip.forcerange = [-GRIPPER_FORCE, GRIPPER_FORCE]
    grip.forcelimited = True
    tie = scene.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=finger2, name2=finger1)
    tie.data[1] = 1.0  # q2 = q1
    tie.solref = [0.005, 1.0]


def joint_addresses(model: mujoco.MjModel, joints: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """qpos and dof addresses of hinge/slide joints, for vectorised reads."""
    qpos = np.array([model.joint(j).qposadr[0] for j in joints])
    dof = np.array([model.joint(j).dofadr[0] for j in joints])
    return qpos, dof
