"""Shared fixtures: one filled-in sample of every message type, and synthetic episodes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from roboreel.recorder.synthetic import SyntheticSpec, write_synthetic_episode
from roboreel.schemas import codec
from roboreel.schemas import messages as m

T0 = 1_700_000_000_000_000_000


def _stamped(msg, ns: int = T0):
    if "timestamp" in msg.DESCRIPTOR.fields_by_name:  # FrameTransforms stamps each transform instead
        codec.set_ns(msg.timestamp, ns)
    return msg


def sample_messages() -> dict[str, object]:
    """topic -> a message with every field that matters set to a non-default value."""
    joints = m.JointStates()
    for i in range(9):
        joints.joints.add(name=f"panda_joint{i}", position=0.1 * i, velocity=-0.2 * i, effort=0.3 * i)
    pose = m.PoseInFrame(frame_id="panda_link0")
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = 0.4, -0.1, 0.25
    pose.pose.orientation.w = 1.0
    tf = m.FrameTransforms()
    t = tf.transforms.add(parent_frame_id="world", child_frame_id="panda_link0")
    t.translation.x, t.rotation.w = 0.1, 1.0
    codec.set_ns(t.timestamp, T0)
    rgb = np.arange(8 * 6 * 3, dtype=np.uint8).reshape(6, 8, 3)
    depth = np.arange(48, dtype="<u2").reshape(6, 8)
    seg = np.arange(48, dtype="<i4").reshape(6, 8)
    action = m.Action(space="ee_delta", values=[0.01, -0.02, 0.03, 0.0, 0.1, -0.1], gripper=1.0, source="teleop")
    codec.set_ns(action.obs_stamp, T0 - 5)
    policy = m.PolicyOutput(
        action=action, skill_index=2, subgoal=codec.tensor(np.ones(4, np.float32)), attention=codec.tensor(np.eye(3))
    )
    codec.set_ns(policy.obs_stamp, T0 - 5)
    sim = m.SimState(
        qpos=codec.tensor(np.linspace(0, 1, 16)),
        qvel=codec.tensor(np.linspace(1, 2, 15)),
        act=codec.tensor(np.zeros(2)),
        time=1.25,
    )
    sim.extra["mocap_pos"].CopyFrom(codec.tensor(np.ones((1, 3))))
    objects = m.ObjectStates(frame_id="world")
    cube = objects.objects.add(name="cube_1")
    cube.pose.position.z, cube.pose.orientation.w = 0.02, 1.0
    status = m.TaskStatus(task_id="pick_place_cube", success=True)
    status.predicates.add(predicate="On(cube_1, plate_1)", value=True)
    segment = m.SkillSegment(episode_id="ep", skill_index=3, label="grasp")
    codec.set_ns(segment.start, T0)
    codec.set_ns(segment.end, T0 + 10**9)
    teleop = m.TeleopCommand(
        device="spacemouse", vx=0.5, vy=-0.5, vz=0.1, wx=0.2, wy=0.0, wz=-0.3, buttons=["gripper"], gripper=1.0
    )
    cloud = m.PointCloud(frame_id="agentview", point_stride=12, data=np.ones((4, 3), np.float32).tobytes())
    cloud.fields.add(name="x", offset=0, type=7)
    out = {
        "panda/joint_states": joints,
        "panda/gripper": m.JointStates(joints=[m.JointState(name="finger", position=0.04)]),
        "panda/ee_pose": pose,
        "panda/tf": tf,
        "panda/action": action,
        "panda/command": m.Action(space="joint_position", values=[0.0] * 7, gripper=-1.0, source="policy"),
        "panda/policy_output": policy,
        "panda/sim_state": sim,
        "panda/object_states": objects,
        "panda/task_status": status,
        "panda/log": m.Log(level=2, message="hello", name="robot"),
        "panda/cameras/agentview/rgb": m.RawImage(
            frame_id="agentview", width=8, height=6, encoding="rgb8", step=24, data=rgb.tobytes()
        ),
        "panda/cameras/agentview/rgb/compressed": m.CompressedImage(
            frame_id="agentview", format="jpeg", data=b"\xff\xd8fakejpeg\xff\xd9"
        ),
        "panda/cameras/agentview/depth": m.RawImage(
            frame_id="agentview", width=8, height=6, encoding="16UC1", step=16, data=depth.tobytes()
        ),
        "panda/cameras/agentview/segmentation": m.RawImage(
            frame_id="agentview", width=8, height=6, encoding="32SC1", step=32, data=seg.tobytes()
        ),
        "panda/cameras/agentview/calibration": m.CameraCalibration(
            frame_id="agentview", width=8, height=6, K=[1, 0, 4, 0, 1, 3, 0, 0, 1]
        ),
        "panda/cameras/agentview/points": cloud,
        "video/cameras/phone/tracks": cloud,
        "teleop/command": teleop,
        "annotations/skills": segment,
    }
    return {topic: _stamped(msg) for topic, msg in out.items()}


@pytest.fixture
def samples() -> dict[str, object]:
    return sample_messages()


@pytest.fixture
def synthetic_dir(tmp_path):
    """A directory with three small synthetic episodes (JPEG camera)."""
    spec = SyntheticSpec(duration_s=1.0, image_size=32)
    for i in range(3):
        write_synthetic_episode(tmp_path, f"ep-{i}", spec, seed=i, start_ns=T0 + i * 10**10)
    return tmp_path


@pytest.fixture
def dataset_dir(tmp_path) -> Path:
    """Two known episodes (``tests.test_datasets.write_known_episode``) in a folder of their own."""
    from tests.test_datasets import write_known_episode

    directory = tmp_path / "episodes"
    directory.mkdir()
    for i in range(2):
        write_known_episode(directory, f"ep{i}", offset=i)
    return directory


@pytest.fixture(scope="session")
def kitchen_demos(tmp_path_factory) -> Path:
    """Three scripted demonstrations of the five-step kitchen task, each with the expert's phases beside it (shared:
    the tests only read them and write sidecars of their own)."""
    from roboreel.cli.main import main as reel  # the recorder's stack: imported by the tests that need it

    out = tmp_path_factory.mktemp("kitchen")
    assert reel(["record", "--task", "kitchen", "--device", "scripted", "--episodes", "3", "--out", str(out)]) == 0
    return out
