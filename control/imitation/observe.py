"""The objects' point clouds in what the robot sees now: its RGB-D cameras' observations, fused in the world's frame.

A robot asked for segmentation (``reel robot --segmentation``) publishes each camera's part ids
beside its colour and depth; its ``info`` names the ids. Each object's pixels with a depth reading
are back-projected with the camera's calibration and carried into the world by the camera's pose
in ``tf`` (OpenCV axes, camera to world), as the video's were into its camera's frame. Several
cameras' points are one cloud: what one camera sees of an object from the front (a mug behind a
cabinet, a few pixels) the hand's camera sees from above.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from google.protobuf.message import Message

from roboreel.schemas.builders import frame_pose
from roboreel.schemas.errors import RoboreelError


class ObservationError(RoboreelError, ValueError):
    """An observation that lacks what imitation needs; the message names the stream and the fix."""


def _raw(message: Message, dtype: str) -> np.ndarray:
    return np.frombuffer(message.data, dtype=dtype).reshape(message.height, message.width)  # type: ignore[attr-defined]


def _stream(observation: Mapping[str, Message], name: str) -> Message:
    if name not in observation:
        fix = "start the robot with --cameras CAMERA --segmentation" if "cameras/" in name else "a robot publishes it"
        raise ObservationError(f"the observation has no {name}: {fix}")
    return observation[name]


def _camera_clouds(observation: Mapping[str, Message], camera: str, ids: Mapping[str, int]) -> dict[str, np.ndarray]:
    base = f"cameras/{camera}"
    depth = _raw(_stream(observation, f"{base}/depth"), "<u2").astype(np.float64) / 1000.0
    parts = _raw(_stream(observation, f"{base}/segmentation"), "<i4")
    k = np.asarray(_stream(observation, f"{base}/calibration").K, dtype=np.float64).reshape(3, 3)  # type: ignore
    pose = frame_pose(_stream(observation, "tf"), camera)
    if pose is None:
        raise ObservationError(f"the observation's tf has no {camera}: the robot publishes its cameras' poses there")
    clouds = {}
    for name, part in ids.items():
        rows, cols = np.nonzero((parts == part) & (depth > 0))
        z = depth[rows, cols]
        points = np.stack([(cols - k[0, 2]) / k[0, 0] * z, (rows - k[1, 2]) / k[1, 1] * z, z], axis=1)
        clouds[name] = points @ pose[:3, :3].T + pose[:3, 3]
    return clouds


def object_clouds(
    observation: Mapping[str, Message], cameras: Sequence[str], ids: Mapping[str, int]
) -> dict[str, np.ndarray]:
    """Each named part's points (N, 3) in the world, from the depth and segmentation of ``cameras`` in
    ``observation`` (stream names without the robot's prefix: ``cameras/agentview/depth``, ``tf``...), all the
    cameras' points of a part together; ``ids`` names the parts."""
    seen = [_camera_clouds(observation, camera, ids) for camera in cameras]
    return {name: np.concatenate([one[name] for one in seen]) if seen else np.zeros((0, 3)) for name in ids}
