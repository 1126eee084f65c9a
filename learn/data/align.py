"""One episode as arrays, one row per control step: observations paired with the action that answered them.

Each recorded action carries ``obs_stamp``, the timestamp of the observation it answers
(ARCHITECTURE.md, time); every stream is read at its latest message at or before that
stamp, whatever its own rate, and the step's observation is built from those messages by
``observation.observation_frame``, the very function a policy node calls on the live
robot's messages. Nothing is interpolated: a policy trained here sees what the robot saw
when it acted.

The label of a step is the action the robot applied, except in a perturbed recording
(``recorder/perturbation.py``, DART): there the robot applied the operator's command plus
noise, and the label is the operator's own command, kept on ``teleop/action`` with the same
``obs_stamp``: what the operator did about the state the noise led to.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.observations import observations_at
from roboreel.schemas.codec import to_ns
from roboreel.schemas.command import LABEL_TOPIC
from roboreel.schemas.errors import RoboreelError

from .observation import ObservationError, camera_streams, observation_frame, streams_for
from .spec import DatasetSpec


class DatasetError(RoboreelError, ValueError):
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


def _labels(reader: EpisodeReader, topics: set[str], applied: list) -> np.ndarray:
    """Each step's label (values + gripper): the operator's own command where the recording kept one, else the
    action applied."""
    intended = {}
    if LABEL_TOPIC in topics:
        intended = {to_ns(m.message.obs_stamp): m.message for m in reader.messages(LABEL_TOPIC)}
    rows = [intended.get(to_ns(a.obs_stamp), a) for a in applied]
    return np.array([[*a.values, a.gripper] for a in rows], dtype=np.float32)


#: The aligned arrays' entry naming the objects of the episode's scene, in the order of the object observations.
SCENE = "scene/objects"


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
        labels = _labels(reader, topics, [actions[i] for i in keep])
        streams = set(streams_for(spec))
        for camera in spec.cameras:  # one colour stream per camera, the compressed one when both were recorded
            compressed, raw = camera_streams(camera)
            if f"{robot}/{compressed}" in topics:
                streams.discard(raw)
        frames, scene = [], None
        for step, observation in enumerate(observations_at(reader, robot, streams, obs_stamps)):
            if scene is None and "object_states" in observation:
                scene = sorted(o.name for o in observation["object_states"].objects)  # type: ignore[attr-defined]
            try:
                frames.append(observation_frame(spec, observation))
            except ObservationError as exc:
                recorded = f"{robot}/{exc.stream}" in topics and not exc.missing
                late = f" at or before control step {step}" if recorded else ""
                stamp = int(obs_stamps[step])
                raise DatasetError(f"{path}: {exc.describe(f'{robot}/')}{late} (obs_stamp {stamp})") from exc
    out = {
        "stamps": obs_stamps,
        "action": labels,
    }
    if scene is not None:  # which object each slot of ``objects`` is: episodes of other scenes must not be mixed
        out[SCENE] = np.array(scene, dtype=str)
    for key in frames[0] if frames else ():
        rows = np.stack([f[key] for f in frames])
        out[key] = rows if key.startswith("image/") else rows.astype(np.float32)
        if rows.ndim == 2 and rows.shape[1] == 0:
            why = "an episode recorded before its robot published them, or a scene without any"
            raise DatasetError(f"{path}: {key} holds no values ({why}): record it again, or leave it out of obs_keys")
    return out
