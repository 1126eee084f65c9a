"""One episode as arrays, one row per control step: observations paired with the action that answered them.

Each recorded action carries ``obs_stamp``, the timestamp of the observation it answers
(DESIGN.md section 3); every observation stream is read at the latest message at or before
that stamp, whatever its own rate. Nothing is interpolated: a policy trained here sees what
the robot saw when it acted.
"""

from __future__ import annotations

import functools
from pathlib import Path

import cv2
import numpy as np

from roboreel.replay.episode_reader import EpisodeReader
from roboreel.schemas.builders import rotation_matrix
from roboreel.schemas.codec import to_ns

from .features import objects_relative
from .spec import LOW_DIM_KEYS, DatasetSpec


class DatasetError(ValueError):
    """An episode that does not fit the dataset spec; the message names the file and what is missing."""


def _pose(p) -> list[float]:
    return [
        p.position.x,
        p.position.y,
        p.position.z,
        p.orientation.w,
        p.orientation.x,
        p.orientation.y,
        p.orientation.z,
    ]


#: Observation key -> the vector one message gives it.
EXTRACT = {
    "joint_pos": lambda m: [j.position for j in m.joints],
    "gripper": lambda m: [j.position for j in m.joints],
    "ee_pos": lambda m: _pose(m.pose)[:3],
    "ee_quat": lambda m: _pose(m.pose)[3:],
    "objects": lambda m: [v for o in sorted(m.objects, key=lambda o: o.name) for v in _pose(o.pose)],
}
EXTRACT["objects_rel"] = EXTRACT["objects"]  # positions only, from the TCP: ``features.objects_relative``


def _control_steps(stamps: np.ndarray, hz: float) -> np.ndarray:
    """Indices of the actions kept at ``hz``: the first at or after each tick (all of them at the recorded rate)."""
    period = 1e9 / hz
    keep, next_tick = [], None
    for i, stamp in enumerate(stamps):
        if next_tick is None or stamp >= next_tick:
            keep.append(i)
            next_tick = stamp + 0.99 * period  # a recorded 20 Hz jitters by microseconds
    return np.asarray(keep, dtype=np.int64)


def _latest_at(stamps: np.ndarray, wanted: np.ndarray, path: Path, topic: str) -> np.ndarray:
    index = np.searchsorted(stamps, wanted, side="right") - 1
    if (index < 0).any():
        first = int(np.argmax(index < 0))
        raise DatasetError(f"{path}: no {topic} at or before control step {first} (obs_stamp {int(wanted[first])})")
    return index


def align_episode(path: str | Path, spec: DatasetSpec) -> dict[str, np.ndarray]:
    """``stamps`` (obs stamps, ns), ``action`` (values + gripper), ``obs/<key>`` and ``image/<camera>`` rows."""
    path = Path(path)
    robot = spec.robot
    with EpisodeReader(path) as reader:
        topics = {t.topic for t in reader.topics()}
        action_topic = f"{robot}/action"
        if action_topic not in topics:
            raise DatasetError(f"{path}: no {action_topic}; a dataset needs the actions the robot applied")
        actions = [m.message for m in reader.messages(action_topic)]
        spaces = {a.space for a in actions}
        if len(spaces) != 1:
            raise DatasetError(f"{path}: actions in several spaces {sorted(spaces)}; a dataset takes one")
        stamps = np.array([to_ns(a.timestamp) for a in actions], dtype=np.int64)
        keep = _control_steps(stamps, spec.control_hz)
        obs_stamps = np.array([to_ns(actions[i].obs_stamp) for i in keep], dtype=np.int64)
        out = {
            "stamps": obs_stamps,
            "action": np.array([[*actions[i].values, actions[i].gripper] for i in keep], dtype=np.float32),
        }
        # each stream read once, though objects_rel also needs the rows of objects and ee_pos
        rows = functools.cache(functools.partial(_rows, reader, topics, path, robot, obs_stamps))
        for key in spec.obs_keys:
            if key == "objects_rel":
                tcp = rows("ee_pos")  # in the frame of the TCP pose's messages
                base = _base_pose(reader, topics, path, robot, _frame_of(reader, f"{robot}/{LOW_DIM_KEYS['ee_pos']}"))
                out[f"obs/{key}"] = objects_relative(rows("objects"), tcp, base)
            else:
                out[f"obs/{key}"] = rows(key)
        for camera in spec.cameras:
            out[f"image/{camera}"] = _camera(reader, topics, path, robot, camera, obs_stamps, spec.image_size)
    return out


def _rows(reader, topics, path: Path, robot: str, obs_stamps: np.ndarray, key: str) -> np.ndarray:
    """The observation ``key`` at each control step: its stream's latest message at or before the obs stamp."""
    topic = f"{robot}/{LOW_DIM_KEYS[key]}"
    if topic not in topics:
        raise DatasetError(f"{path}: no {topic}, needed for the observation {key!r}")
    messages = [m.message for m in reader.messages(topic)]
    source = np.array([to_ns(m.timestamp) for m in messages], dtype=np.int64)
    order = np.argsort(source, kind="stable")
    index = order[_latest_at(source[order], obs_stamps, path, topic)]
    return np.array([EXTRACT[key](messages[i]) for i in index], dtype=np.float32)


def _frame_of(reader, topic: str) -> str:
    return next(iter(reader.messages(topic))).message.frame_id


def _base_pose(reader, topics, path: Path, robot: str, base_frame: str) -> np.ndarray:
    """The 4x4 pose in the world of ``base_frame`` (the TCP's), from the first ``<robot>/tf`` that has it (the base
    does not move)."""
    topic = f"{robot}/tf"
    if topic in topics:
        for m in reader.messages(topic):
            for t in m.message.transforms:
                if t.child_frame_id == base_frame:
                    pose = np.eye(4)
                    r = t.rotation
                    pose[:3, :3] = rotation_matrix([r.w, r.x, r.y, r.z])
                    pose[:3, 3] = [t.translation.x, t.translation.y, t.translation.z]
                    return pose
    raise DatasetError(f"{path}: no {base_frame} in {topic}, needed for objects_rel (record it again with reel record)")


def _camera(reader, topics, path, robot, camera, obs_stamps, size) -> np.ndarray:
    """The camera's frames at the control steps, decoded only where used, resized to ``size``."""
    base = f"{robot}/cameras/{camera}"
    topic = next((t for t in (f"{base}/rgb/compressed", f"{base}/rgb") if t in topics), None)
    if topic is None:
        raise DatasetError(f"{path}: no {base}/rgb/compressed or {base}/rgb; record with --cameras {camera}")
    raws = list(reader.iter_raw(topic))
    source = np.array([r.publish_time for r in raws], dtype=np.int64)
    index = _latest_at(source, obs_stamps, path, topic)
    frames = np.empty((len(index), size, size, 3), dtype=np.uint8)
    decoded: dict[int, np.ndarray] = {}
    for row, i in enumerate(index):
        if i not in decoded:
            msg = reader.decode(raws[i])
            if topic.endswith("compressed"):
                image = cv2.cvtColor(
                    cv2.imdecode(np.frombuffer(msg.data, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB
                )
            else:
                image = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.width, 3)
            decoded[i] = cv2.resize(image, (size, size), interpolation=cv2.INTER_AREA)
        frames[row] = decoded[i]
    return frames
