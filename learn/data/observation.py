"""What a policy sees at one control step, built from the robot's messages: the one observation path.

Training builds each step of an episode from the messages recorded at or before the step's
``obs_stamp`` (``align``); acting builds it from the messages the robot just published (the
policy node). Both call ``observation_frame``, so a policy acts on exactly the kind of
observation it was trained on. A frame holds ``obs/<key>`` (float rows) and
``image/<camera>`` (H x W x 3 uint8 at the dataset's image size).

``objects_rel`` is each object's position relative to the TCP, in the world's axes (objects
sorted by name, x, y, z each). robomimic's low-dimensional observations carry the same
(``gripper_to_cube_pos``): where the object is from the hand generalises across placements
far better than the two absolute positions a policy would have to subtract itself. The TCP
pose is published in the robot's base frame and the objects in the world, so the base's pose
(``tf``, world -> base) brings the TCP into the world first.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import cv2
import numpy as np
from google.protobuf.message import Message

from roboreel.schemas.builders import frame_pose
from roboreel.schemas.errors import RoboreelError

from .spec import DatasetSpec

#: Values per object in the ``objects`` observation: x, y, z, qw, qx, qy, qz.
POSE_VALUES = 7


class ObservationError(RoboreelError, KeyError):
    """An observation that lacks a stream (or a frame in its ``tf``) that ``needed_by`` needs."""

    def __init__(self, stream: str, needed_by: str, missing: str = "", fix: str = "") -> None:
        super().__init__(stream)
        self.stream, self.needed_by, self.missing, self.fix = stream, needed_by, missing, fix

    def describe(self, prefix: str = "") -> str:
        """The sentence, with the stream named as a topic of ``prefix`` (e.g. ``panda/``)."""
        what = f"no {self.missing} in {prefix}{self.stream}" if self.missing else f"no {prefix}{self.stream}"
        return f"{what}, needed for {self.needed_by}" + (f" ({self.fix})" if self.fix else "")

    def __str__(self) -> str:  # KeyError quotes its argument; this is a sentence
        return self.describe()


def _pose(p) -> list[float]:
    o = p.orientation
    return [p.position.x, p.position.y, p.position.z, o.w, o.x, o.y, o.z]


def objects_relative(objects: np.ndarray, tcp_in_base: np.ndarray, base_in_world: np.ndarray) -> np.ndarray:
    """(n, 3k) from ``objects`` rows (n, 7k, world), TCP positions (n, 3, base frame) and the 4x4 base pose."""
    objects = np.asarray(objects, dtype=np.float64)
    positions = objects.reshape(len(objects), -1, POSE_VALUES)[:, :, :3]
    tcp = np.asarray(tcp_in_base, dtype=np.float64) @ base_in_world[:3, :3].T + base_in_world[:3, 3]
    return (positions - tcp[:, None, :]).reshape(len(objects), -1)


def base_pose(observation: Mapping[str, Message], frame: str) -> np.ndarray:
    """The 4x4 pose in the world of the robot's ``frame`` (the TCP's), from the observation's ``tf``."""
    tf = observation.get("tf")
    pose = frame_pose(tf, frame) if tf is not None else None
    if pose is not None:
        return pose
    raise ObservationError("tf", "objects_rel", missing=frame, fix="record it again with reel record")


def _objects(observation: Mapping[str, Message]) -> np.ndarray:
    states = _stream(observation, "object_states", "objects")
    return np.array([v for o in sorted(states.objects, key=lambda o: o.name) for v in _pose(o.pose)])  # type: ignore[attr-defined]


def _articulations(observation: Mapping[str, Message]) -> np.ndarray:
    """Every articulation's joint value (a knob's angle, a drawer's travel), by part and then articulation name."""
    states = _stream(observation, "object_states", "articulations")
    objects = sorted(states.objects, key=lambda o: o.name)  # type: ignore[attr-defined]
    return np.array([o.joints[name] for o in objects for name in sorted(o.joints)], dtype=np.float64)


def _objects_rel(observation: Mapping[str, Message]) -> np.ndarray:
    objects = _objects(observation)
    tcp = _stream(observation, "ee_pose", "objects_rel")
    base = base_pose(observation, tcp.frame_id)  # type: ignore[attr-defined]
    return objects_relative(objects[None], np.array(_pose(tcp.pose)[:3])[None], base)[0]  # type: ignore[attr-defined]


def _stream(observation: Mapping[str, Message], stream: str, key: str) -> Message:
    message = observation.get(stream)
    if message is None:
        raise ObservationError(stream, f"the observation {key!r}")
    return message


#: Observation key -> the stream it reads (without the ``<robot>/`` prefix) and how.
LOW_DIM: dict[str, tuple[str, Callable[[Mapping[str, Message]], np.ndarray]]] = {
    "joint_pos": ("joint_states", lambda o: np.array([j.position for j in o["joint_states"].joints])),
    "gripper": ("gripper", lambda o: np.array([j.position for j in o["gripper"].joints])),
    "ee_pos": ("ee_pose", lambda o: np.array(_pose(o["ee_pose"].pose)[:3])),
    "ee_quat": ("ee_pose", lambda o: np.array(_pose(o["ee_pose"].pose)[3:])),
    "objects": ("object_states", _objects),
    "objects_rel": ("object_states", _objects_rel),
    "articulations": ("object_states", _articulations),
}
#: The streams ``objects_rel`` reads besides its own.
RELATIVE_TO = ("ee_pose", "tf")


def camera_streams(camera: str) -> tuple[str, str]:
    """The streams a camera's colour may come on, the preferred first."""
    return f"cameras/{camera}/rgb/compressed", f"cameras/{camera}/rgb"


def streams_for(spec: DatasetSpec) -> set[str]:
    """Every stream an observation of ``spec`` may read."""
    streams = {LOW_DIM[key][0] for key in spec.obs_keys}
    if "objects_rel" in spec.obs_keys:
        streams.update(RELATIVE_TO)
    for camera in spec.cameras:
        streams.update(camera_streams(camera))
    return streams


def decode_image(message: Message, size: int) -> np.ndarray:
    """A CompressedImage (JPEG/PNG) or rgb8 RawImage as H x W x 3 RGB, resized to ``size``."""
    if hasattr(message, "format"):  # CompressedImage
        bgr = cv2.imdecode(np.frombuffer(message.data, np.uint8), cv2.IMREAD_COLOR)  # type: ignore[attr-defined]
        image = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    else:
        image = np.frombuffer(message.data, np.uint8).reshape(message.height, message.width, 3)  # type: ignore[attr-defined]
    return cv2.resize(image, (size, size), interpolation=cv2.INTER_AREA)


def observation_frame(spec: DatasetSpec, observation: Mapping[str, Message]) -> dict[str, np.ndarray]:
    """The frame of ``spec``'s keys and cameras from one observation (stream -> its latest message)."""
    frame: dict[str, np.ndarray] = {}
    for key in spec.obs_keys:
        stream, extract = LOW_DIM[key]
        _stream(observation, stream, key)
        frame[f"obs/{key}"] = extract(observation)
    for camera in spec.cameras:
        message = next((observation[s] for s in camera_streams(camera) if s in observation), None)
        if message is None:
            fix = f"record with --cameras {camera}"
            raise ObservationError(camera_streams(camera)[0], f"the camera {camera!r}", fix=fix)
        frame[f"image/{camera}"] = decode_image(message, spec.image_size)
    return frame
