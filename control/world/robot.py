"""The Panda as MuJoCo bodies: the example-robot-data URDF, impedance actuators and a gripper.

The joint-impedance law (deoxys' gains, ARCHITECTURE.md section 5) runs inside MuJoCo at the
physics rate: each arm joint has a servo ``tau = kp (q* - q) - kd dq`` saturated at the
joint's effort limit, and the arm's bodies are gravity-compensated (MuJoCo's ``gravcomp``).
MuJoCo integrates the damping implicitly (``implicitfast``) and no Python runs between
physics steps, which is what keeps the full loop far faster than real time. The gripper
is a position servo on finger 1 with finger 2 tied to it by a joint equality (URDF's
mimic, which MuJoCo does not import).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import mujoco
import numpy as np

from roboreel.replay.robots import RobotDescription
from roboreel.replay.robots import panda as panda_description

from .. import panda

PREFIX = "robot/"
GRIPPER_KP = 2000.0
GRIPPER_KV = 500.0  # fingers close at about 0.14 m/s: fast enough, and they do not tunnel through thin handles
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
        return [j + "_servo" for j in self.arm_joints]

    @property
    def gripper_actuator(self) -> str:
        return self.prefix + "gripper"


def mujoco_urdf(description: RobotDescription) -> str:
    """The URDF text rewritten so ``mujoco.MjSpec.from_string`` loads it with its collision meshes.

    MuJoCo does not resolve ``package://`` paths and cannot read the ``.dae`` visual meshes, so the
    mesh paths are made relative to the collision-mesh folder and the visual elements are dropped
    (the collision meshes are what is rendered).
    """
    text = description.urdf.read_text()
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    text = re.sub(r"package://[^\"']*/([\w.-]+?)\.(?:dae|stl|obj)", r"\1.stl", text)
    compiler = (
        f'<mujoco><compiler meshdir="{description.collision_meshes}" balanceinertia="true" '
        'discardvisual="true" fusestatic="false"/></mujoco>'
    )
    return re.sub(r"(<robot\b[^>]*>)", r"\1" + compiler, text, count=1)


def add_panda(scene: mujoco.MjSpec, base_pos: tuple[float, float, float], names: RobotNames = RobotNames()) -> None:
    """Attach the Panda at ``base_pos`` (facing +x), with its actuators."""
    robot = mujoco.MjSpec.from_string(mujoco_urdf(panda_description()))
    for body in robot.bodies:
        body.gravcomp = 1.0
    frame = scene.worldbody.add_frame(pos=list(base_pos))
    scene.attach(robot, frame=frame, prefix=names.prefix)
    # The scene's XML (attached to episodes so they can be re-simulated) names the robot's meshes by file name:
    # it compiles on its own only if it says where they are. The scene has no other mesh files.
    scene.meshdir = robot.meshdir
    arm = zip(
        names.arm_joints, names.arm_actuators, panda.KP, panda.KD, panda.EFFORT, panda.LOWER, panda.UPPER, strict=True
    )
    for joint, actuator, kp, kd, effort, lower, upper in arm:
        _servo(scene, actuator, joint, kp, kd, effort, (lower, upper))
    finger1, finger2 = names.finger_joints
    _servo(
        scene,
        names.gripper_actuator,
        finger1,
        GRIPPER_KP,
        GRIPPER_KV,
        GRIPPER_FORCE,
        (panda.FINGER_SQUEEZE, panda.FINGER_OPEN),
    )
    for finger in ("panda_leftfinger", "panda_rightfinger"):
        for pad in scene.body(names.prefix + finger).geoms:
            # Stiff, high-friction pads that win contact-parameter mixing: soft defaults let 70 N sink them in.
            pad.priority = 1
            pad.condim = 4
            pad.friction = [1.5, 0.01, 0.0001]
            pad.solref = [0.004, 1.0]
            pad.solimp = [0.95, 0.99, 0.001, 0.5, 2.0]
    tie = scene.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=finger2, name2=finger1)
    tie.data[1] = 1.0  # q2 = q1
    tie.solref = [0.005, 1.0]


def _servo(
    scene: mujoco.MjSpec, name: str, joint: str, kp: float, kd: float, force: float, ctrl_range: tuple[float, float]
) -> None:
    """A position servo with damping, saturated at ``force``: ctrl is the joint target."""
    servo = scene.add_actuator(name=name, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    servo.gainprm[0] = kp
    servo.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    servo.biasprm[1] = -kp
    servo.biasprm[2] = -kd
    servo.ctrlrange = list(ctrl_range)
    servo.ctrllimited = True
    servo.forcerange = [-force, force]
    servo.forcelimited = True


def joint_addresses(model: mujoco.MjModel, joints: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """qpos and dof addresses of hinge/slide joints, for vectorised reads."""
    qpos = np.array([model.joint(j).qposadr[0] for j in joints])
    dof = np.array([model.joint(j).dofadr[0] for j in joints])
    return qpos, dof
