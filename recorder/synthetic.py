"""Synthetic episodes with every stream a simulated Panda episode has.

Until a real robot or simulator is attached, this is the data that exercises the log
stack end to end: ``make demo``, the crash-recovery test (``--realtime`` paces messages
on the wall clock so a killed writer can be checked against the 1 s bound), and the
benchmarks. The streams follow ARCHITECTURE.md: joint states and EE pose at 100 Hz, actions,
sim state, object states and task status at 20 Hz, camera RGB (raw or JPEG), depth in
millimetres and calibration at the camera rate.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roboreel.schemas import builders as build
from roboreel.schemas import codec
from roboreel.schemas.command import Command
from roboreel.schemas.episode_meta import EpisodeMetadata
from roboreel.schemas.messages import JointStates, PoseInFrame, SimState

from .episode_writer import EpisodeWriter

JOINTS = [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1", "panda_finger_joint2"]
#: OpenCV's default JPEG quality, which synthetic episodes have always used.
JPEG_QUALITY = 95


@dataclass(frozen=True)
class SyntheticSpec:
    duration_s: float = 2.0
    state_hz: float = 100.0
    control_hz: float = 20.0
    camera_hz: float = 10.0
    image_size: int = 64  # 0: no camera
    jpeg: bool = True
    robot: str = "panda"
    cameras: tuple[str, ...] = ("agentview",)


def _joint_states(t: float, stamp: int) -> JointStates:
    msg = JointStates()
    codec.set_ns(msg.timestamp, stamp)
    for i, name in enumerate(JOINTS):
        msg.joints.add(name=name, position=0.3 * math.sin(t + i), velocity=0.3 * math.cos(t + i), effort=0.1 * i)
    return msg


def _ee_pose(t: float, stamp: int) -> PoseInFrame:
    msg = PoseInFrame(frame_id="panda_link0")
    codec.set_ns(msg.timestamp, stamp)
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = 0.5 + 0.1 * math.sin(t), 0.1 * math.cos(t), 0.3
    msg.pose.orientation.w = 1.0
    return msg


def _frame(step: int, size: int, rng: np.random.Generator) -> np.ndarray:
    yy, xx = np.mgrid[0:size, 0:size]
    base = np.stack([(xx + step) % 256, (yy + 2 * step) % 256, np.full_like(xx, 128)], axis=-1).astype(np.uint8)
    return np.clip(base + rng.integers(0, 8, base.shape, dtype=np.uint8), 0, 255).astype(np.uint8)


def _camera_messages(step: int, stamp: int, spec: SyntheticSpec, rng: np.random.Generator) -> dict[str, object]:
    rgb = _frame(step, spec.image_size, rng)
    depth_mm = (1000 + 10 * rgb[..., 0].astype(np.uint16)).astype("<u2")
    f = spec.image_size / (2 * math.tan(math.radians(45) / 2))
    c = spec.image_size / 2
    k = np.array([[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]])
    quality = JPEG_QUALITY if spec.jpeg else None
    messages: dict[str, object] = {}
    poses = {}
    for i, camera in enumerate(spec.cameras):
        messages.update(build.camera_frame(spec.robot, camera, rgb, depth_mm, k, stamp, jpeg_quality=quality))
        poses[camera] = np.eye(4)
        poses[camera][:3, 3] = [1.0 + 0.2 * i, 0.0, 1.0]  # somewhere in front of the robot, one beside the other
    messages[f"{spec.robot}/tf"] = build.frame_transforms(build.WORLD_FRAME, poses, stamp)
    return messages


def _control_messages(t: float, stamp: int, obs_stamp: int, spec: SyntheticSpec, success: bool) -> dict[str, object]:
    values = [0.01 * math.cos(t), 0.01 * math.sin(t), 0.0, 0.0, 0.0, 0.0]
    gripper = 1.0 if t > spec.duration_s / 2 else -1.0
    sim = SimState(
        qpos=codec.tensor([0.3 * math.sin(t + i) for i in range(16)]),
        qvel=codec.tensor([0.3 * math.cos(t + i) for i in range(15)]),
        act=codec.tensor([]),
        time=t,
    )
    cube = (0.5, 0.0, 0.02 + (0.1 if success else 0.0), 1.0, 0.0, 0.0, 0.0)
    return {
        f"{spec.robot}/action": Command("ee_delta", np.asarray(values, dtype=float), gripper).to_action(
            stamp=stamp, obs_stamp=obs_stamp, source="scripted"
        ),
        f"{spec.robot}/sim_state": build.stamped(sim, stamp),
        f"{spec.robot}/object_states": build.object_states({"cube_1": cube}, stamp),
        f"{spec.robot}/task_status": build.task_status("synthetic_lift", {"Up(cube_1)": success}, stamp),
    }


def write_synthetic_episode(
    out_dir: str | Path,
    episode_id: str,
    spec: SyntheticSpec = SyntheticSpec(),
    *,
    seed: int = 0,
    start_ns: int = 1_700_000_000_000_000_000,
    realtime: bool = False,
    progress=None,
    model_xml: str | None = None,
) -> Path:
    """Write one synthetic episode; with ``realtime`` the log times are the wall clock, paced. ``model_xml`` (a
    MuJoCo scene holding a ``cube_1``) is attached as a recorded episode's model is, so a view draws its world."""
    rng = np.random.default_rng(seed)
    t_start = time.time_ns() if realtime else start_ns
    meta = EpisodeMetadata(
        episode_id=episode_id,
        task_id="synthetic_lift",
        language_instruction="lift the cube",
        robot=spec.robot,
        source="scripted",
        seed=seed,
        created_ns=t_start,
    )
    steps = int(spec.duration_s * spec.state_hz)
    per_control = max(1, round(spec.state_hz / spec.control_hz))
    per_camera = max(1, round(spec.state_hz / spec.camera_hz))
    with EpisodeWriter(out_dir, meta) as writer:
        writer.attach("task.yaml", b"task: synthetic_lift\ngoal: [Up(cube_1)]\n", "application/yaml")
        if model_xml is not None:
            writer.attach("model.xml", model_xml.encode(), "application/xml")
        for step in range(steps):
            t = step / spec.state_hz
            stamp = t_start + int(t * 1e9)
            if realtime:
                time.sleep(max(0.0, (stamp - time.time_ns()) / 1e9))
            messages: dict[str, object] = {
                f"{spec.robot}/joint_states": _joint_states(t, stamp),
                f"{spec.robot}/ee_pose": _ee_pose(t, stamp),
            }
            if spec.image_size and step % per_camera == 0:
                messages.update(_camera_messages(step, stamp, spec, rng))
            if step % per_control == 0:
                messages.update(_control_messages(t, stamp, stamp, spec, success=t > 0.75 * spec.duration_s))
            for topic, msg in messages.items():
                log_time = time.time_ns() if realtime else stamp
                writer.write(topic, msg, log_time=log_time)  # type: ignore[arg-type]
                if progress is not None:
                    progress(topic, log_time)
        return writer.close("success")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Write synthetic Panda-like episodes (all roboreel streams).")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--duration", type=float, default=2.0, help="seconds per episode")
    parser.add_argument("--image-size", type=int, default=64, help="camera resolution; 0 for no camera")
    parser.add_argument("--raw", action="store_true", help="raw RGB frames instead of JPEG")
    parser.add_argument("--realtime", action="store_true", help="pace on the wall clock; print each write")
    parser.add_argument("--prefix", default="synthetic")
    args = parser.parse_args(argv)
    spec = SyntheticSpec(duration_s=args.duration, image_size=args.image_size, jpeg=not args.raw)

    def report(topic: str, log_time: int) -> None:
        print(f"{log_time} {topic}", flush=True)

    for i in range(args.episodes):
        path = write_synthetic_episode(
            args.out,
            f"{args.prefix}-{i:03d}",
            spec,
            seed=i,
            realtime=args.realtime,
            progress=report if args.realtime else None,
        )
        if not args.realtime:
            print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
