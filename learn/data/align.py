"""One episode as arrays, one row per control step: observations paired with the action that answered them.

Each recorded action carries ``obs_stamp``, the timestamp of the observation it answers
(ARCHITECTURE.md, time); every stream is read at its latest message at or before that
stamp, whatever its own rate, and the step's observation is built from those messages by
``observation.observation_frame``, the very function a policy node calls on the live
robot's messages. Nothing is interpolated: a policy trained here sees what the robot saw
when it acted.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from roboreel.replay.episode_reader import EpisodeReader
from roboreel.schemas.codec import to_ns

from .observation import ObservationError, camera_streams, observation_frame, streams_for
from .spec import DatasetSpec


class DatasetError(ValueError):
    """An episode that does not fit the dataset spec; the message names the file and what is missing."""


def _control_steps(stamps: np.ndarray, hz: float) -> np.ndarray:
    """Indices of the actions kept at ``hz``: the first at or after each tick (all of them at the recorded rate)."""
    period = 1e9 / hz
    keep, next_tick = [], None
    for i, stamp in enumerate(stamps):
        if next_tick is None or stamp >= next_tick:
            keep.append(i)
            next_tick = stamp + 0.99 * period  # a recorded 20 Hz jitters by microseconds
    return np.asarray(keep, dtype=np.int64)


class _Stream:
    """One recorded stream, decoded only where a control step reads it."""

    def __init__(self, reader: EpisodeReader, topic: str) -> None:
        self._reader = reader
        self.raws = sorted(reader.iter_raw(topic), key=lambda r: r.publish_time)
        self.stamps = np.array([r.publish_time for r in self.raws], dtype=np.int64)
        self._decoded: dict[int, object] = {}

    def at(self, index: int):
        if index not in self._decoded:
            self._decoded[index] = self._reader.decode(self.raws[index])
        return self._decoded[index]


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
        streams = {s: _Stream(reader, f"{robot}/{s}") for s in streams_for(spec) if f"{robot}/{s}" in topics}
        for camera in spec.cameras:  # one colour stream per camera, the compressed one when both were recorded
            compressed, raw = camera_streams(camera)
            if compressed in streams:
                streams.pop(raw, None)
        # per stream, the index of its latest message at or before each step's obs stamp (-1: none yet)
        latest = {s: np.searchsorted(st.stamps, obs_stamps, side="right") - 1 for s, st in streams.items()}
        frames = []
        for step, stamp in enumerate(obs_stamps):
            observation = {s: streams[s].at(int(i[step])) for s, i in latest.items() if i[step] >= 0}
            try:
                frames.append(observation_frame(spec, observation))
            except ObservationError as exc:
                late = "" if exc.stream not in streams or exc.missing else f" at or before control step {step}"
                raise DatasetError(f"{path}: {exc.describe(f'{robot}/')}{late} (obs_stamp {int(stamp)})") from exc
    out = {
        "stamps": obs_stamps,
        "action": np.array([[*actions[i].values, actions[i].gripper] for i in keep], dtype=np.float32),
    }
    for key in frames[0] if frames else ():
        rows = np.stack([f[key] for f in frames])
        out[key] = rows if key.startswith("image/") else rows.astype(np.float32)
    return out
