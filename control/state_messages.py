"""The simulated robot's state as the typed messages a real robot driver would publish (ARCHITECTURE.md sections 2-4).

One place turns the environment into messages, so the robot node, policy evaluation and
anything else that records the simulator produce the same topics with the same contents:
joint states, gripper, TCP pose, camera RGB (JPEG or raw) + depth (16-bit millimetres) +
calibration, object poses, task status, and the full simulator state that lets an episode
be re-simulated exactly (``sim_state`` carries MuJoCo's integration state and the
controller's targets in its ``extra`` map, and ``env_state_from`` turns it back).
"""

from __future__ import annotations

import numpy as np
from google.protobuf.message import Message

from ..schemas import builders as build
from ..schemas import codec
from ..schemas.messages import MESSAGE_TYPES
from . import panda
from .env import EnvState, PandaEnv
from .world.cameras import CameraFrame

JointStates = MESSAGE_TYPES["foxglove.JointStates"]
PoseInFrame = MESSAGE_TYPES["foxglove.PoseInFrame"]
SimState = MESSAGE_TYPES["roboreel.SimState"]

BASE_FRAME = "panda_link0"
_MUJOCO_STATE = "mujoco_integration"


def joint_states(env: PandaEnv, stamp: int) -> Message:
    msg = JointStates()
    obs_q, obs_v = env.data.qpos[env.arm_qpos], env.data.qvel[env.arm_qvel]
    torque = env.data.qfrc_actuator[env.arm_qvel]
    for name, q, v, tau in zip(panda.ARM_JOINTS, obs_q, obs_v, torque, strict=True):
        msg.joints.add(name=name, position=float(q), velocity=float(v), effort=float(tau))
    return build.stamped(msg, stamp)


def gripper_state(env: PandaEnv, stamp: int) -> Message:
    msg = JointStates()
    for name, q in zip(panda.FINGER_JOINTS, env.data.qpos[env.finger_qpos], strict=True):
        msg.joints.add(name=name, position=float(q))
    return build.stamped(msg, stamp)


def ee_pose(env: PandaEnv, stamp: int) -> Message:
    obs = env.tcp_pose()
    quat = build.quaternion_wxyz(obs[:3, :3])
    msg = PoseInFrame(frame_id=BASE_FRAME)
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = (float(v) for v in obs[:3, 3])
    o.w, o.x, o.y, o.z = (float(v) for v in quat)
    return build.stamped(msg, stamp)


def object_states(env: PandaEnv, stamp: int) -> Message:
    return build.object_states(env.object_poses(), stamp, joints=env.articulation_values())


def frame_transforms(env: PandaEnv, cameras: dict[str, CameraFrame], stamp: int) -> Message:
    """Where the robot's base and each camera are in the world (camera poses in OpenCV axes), as a driver's tf."""
    base = np.eye(4)
    base[:3, 3] = env.base_pos
    poses = {BASE_FRAME: base} | {camera: frame.extrinsics for camera, frame in cameras.items()}
    return build.frame_transforms(build.WORLD_FRAME, poses, stamp)


def task_status(env: PandaEnv, stamp: int) -> Message:
    return build.task_status(env.task.name, env.goal_values(), stamp)


def sim_state(env: PandaEnv, stamp: int, step: int = 0) -> Message:
    """The exact simulator state; ``step`` counts the control steps since the episode began."""
    msg = state_message(env.get_state(), stamp)
    msg.qpos.CopyFrom(codec.tensor(env.data.qpos))
    msg.qvel.CopyFrom(codec.tensor(env.data.qvel))
    msg.act.CopyFrom(codec.tensor(env.data.act))
    msg.time, msg.step = float(env.data.time), step
    return msg


def state_message(state: EnvState, stamp: int) -> Message:
    """A ``SimState`` carrying just what ``env_state_from`` restores (a robot node's ``restore`` takes one)."""
    msg = SimState()
    msg.extra[_MUJOCO_STATE].CopyFrom(codec.tensor(state.mujoco))
    msg.extra["joint_target"].CopyFrom(codec.tensor(state.joint_target))
    msg.extra["finger_target"].CopyFrom(codec.tensor([state.finger_target]))
    return build.stamped(msg, stamp)


def env_state_from(msg: Message) -> EnvState:
    """The exact environment state a ``sim_state`` message carries (as written by ``sim_state``)."""
    if _MUJOCO_STATE not in msg.extra:  # type: ignore[attr-defined]
        raise ValueError("this sim_state has no MuJoCo integration state (it was not written by roboreel's robot)")
    extra = msg.extra  # type: ignore[attr-defined]
    return EnvState(
        codec.array(extra[_MUJOCO_STATE]).astype(float),
        codec.array(extra["joint_target"]).astype(float),
        float(codec.array(extra["finger_target"])[0]),
    )


def camera_messages(
    prefix: str,
    camera: str,
    frame: CameraFrame,
    stamp: int,
    *,
    jpeg: bool = True,
    quality: int = 90,
    segmentation: bool = False,
) -> dict[str, Message]:
    """Topic -> message for one camera frame: RGB (JPEG or raw rgb8), depth (16UC1 mm) and calibration, and with
    ``segmentation`` each pixel's part id (32SC1; the robot's ``info`` names the ids)."""
    depth = build.depth_to_mm(frame.depth)
    return build.camera_frame(
        prefix, camera, frame.rgb, depth, frame.intrinsics, stamp, jpeg_quality=quality if jpeg else None,
        segmentation=frame.segmentation if segmentation else None,
    )  # fmt: skip
