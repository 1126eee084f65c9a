"""Typed messages from plain arrays: one way to fill each, shared by every producer.

The robot node, video capture, synthetic episodes and policy rollouts all publish
camera frames, object poses, task status and actions; building them here keeps their
conventions identical (frame ids, encodings, row-major K, P = [K | 0], depth in
rounded 16-bit millimetres with 0 for no reading, quaternions w-first in poses).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import cv2
import mujoco
import numpy as np
from google.protobuf.message import Message

from . import codec
from .messages import MESSAGE_TYPES

CameraCalibration = MESSAGE_TYPES["foxglove.CameraCalibration"]
CompressedImage = MESSAGE_TYPES["foxglove.CompressedImage"]
FrameTransforms = MESSAGE_TYPES["foxglove.FrameTransforms"]
ObjectStates = MESSAGE_TYPES["roboreel.ObjectStates"]
RawImage = MESSAGE_TYPES["foxglove.RawImage"]
TaskStatus = MESSAGE_TYPES["roboreel.TaskStatus"]

WORLD_FRAME = "world"
DEPTH_MM_MAX = 65535


def stamped(message: Message, stamp: int) -> Message:
    codec.set_ns(message.timestamp, stamp)  # type: ignore[attr-defined]
    return message


# --- images --------------------------------------------------------------------------------------
def depth_to_mm(metres: np.ndarray) -> np.ndarray:
    """Metric depth as 16-bit millimetres, rounded; NaN, infinite, non-positive and out-of-range readings become 0."""
    with np.errstate(over="ignore"):  # a huge finite reading overflows to inf, which is then no reading either
        mm = np.rint(np.asarray(metres, dtype=np.float64) * 1000.0)
    mm = np.nan_to_num(mm, nan=0.0, posinf=0.0, neginf=0.0)
    mm[(mm <= 0) | (mm > DEPTH_MM_MAX)] = 0
    return mm.astype("<u2")


def jpeg_image(camera: str, rgb: np.ndarray, stamp: int, quality: int = 90) -> Message:
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError(f"OpenCV could not JPEG-encode a frame of shape {rgb.shape} from {camera}")
    return stamped(CompressedImage(frame_id=camera, format="jpeg", data=data.tobytes()), stamp)


def raw_image(camera: str, pixels: np.ndarray, encoding: str, stamp: int) -> Message:
    """A RawImage with packed rows: ``rgb8`` (H, W, 3) uint8, ``16UC1`` depth mm, ``32SC1`` segmentation."""
    pixels = np.ascontiguousarray(pixels)
    height, width = pixels.shape[:2]
    image = RawImage(
        frame_id=camera, width=width, height=height, encoding=encoding, step=pixels.strides[0], data=pixels.tobytes()
    )
    return stamped(image, stamp)


def calibration(
    camera: str,
    k: np.ndarray,
    width: int,
    height: int,
    stamp: int,
    *,
    distortion_model: str = "plumb_bob",
    distortion: Sequence[float] = (0.0,) * 5,
) -> Message:
    """Foxglove CameraCalibration from a 3x3 K: R identity, P = [K | 0] (a monocular camera)."""
    k = np.asarray(k, dtype=float)
    msg = CameraCalibration(
        frame_id=camera,
        width=int(width),
        height=int(height),
        distortion_model=distortion_model,
        D=[float(v) for v in distortion],
        K=[float(v) for v in k.flatten()],
        R=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
        P=[k[0, 0], 0, k[0, 2], 0, 0, k[1, 1], k[1, 2], 0, 0, 0, 1.0, 0],
    )
    return stamped(msg, stamp)


def camera_frame(
    prefix: str,
    camera: str,
    rgb: np.ndarray,
    depth_mm: np.ndarray,
    k: np.ndarray,
    stamp: int,
    *,
    jpeg_quality: int | None = 90,
    segmentation: np.ndarray | None = None,
) -> dict[str, Message]:
    """Topic -> message for one RGB-D frame: RGB (JPEG, or raw rgb8 when ``jpeg_quality`` is None), 16UC1 depth,
    calibration, and the segmentation when given."""
    base = f"{prefix}/cameras/{camera}"
    out: dict[str, Message] = {}
    if jpeg_quality is None:
        out[f"{base}/rgb"] = raw_image(camera, rgb, "rgb8", stamp)
    else:
        out[f"{base}/rgb/compressed"] = jpeg_image(camera, rgb, stamp, jpeg_quality)
    out[f"{base}/depth"] = raw_image(camera, depth_mm.astype("<u2", copy=False), "16UC1", stamp)
    out[f"{base}/calibration"] = calibration(camera, k, depth_mm.shape[1], depth_mm.shape[0], stamp)
    if segmentation is not None:
        out[f"{base}/segmentation"] = raw_image(camera, segmentation.astype("<i4", copy=False), "32SC1", stamp)
    return out


# --- poses and state -----------------------------------------------------------------------------
def quaternion_wxyz(rotation: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.asarray(rotation, dtype=float).flatten())
    return quat


def quat_to_matrix(wxyz: Sequence[float]) -> np.ndarray:
    """The 3x3 rotation of a quaternion (w, x, y, z), which need not be normalised: the inverse of
    ``quaternion_wxyz``. MuJoCo's two calls take a tenth of numpy's norm and division on four numbers, and the
    controller calls this once per ``ee_pose`` command."""
    unit = np.array(wxyz, dtype=float)
    mujoco.mju_normalize4(unit)
    matrix = np.empty(9)
    mujoco.mju_quat2Mat(matrix, unit)
    return matrix.reshape(3, 3)


def frame_pose(transforms: Message, frame: str) -> np.ndarray | None:
    """The 4x4 pose of ``frame`` in a FrameTransforms message's parent (what ``frame_transforms`` wrote), or None when
    it holds no transform to that frame."""
    for t in transforms.transforms:  # type: ignore[attr-defined]
        if t.child_frame_id == frame:
            pose = np.eye(4)
            r = t.rotation
            pose[:3, :3] = quat_to_matrix([r.w, r.x, r.y, r.z])
            pose[:3, 3] = [t.translation.x, t.translation.y, t.translation.z]
            return pose
    return None


def frame_transforms(parent: str, poses: Mapping[str, np.ndarray], stamp: int) -> Message:
    """FrameTransforms with the 4x4 pose in ``parent`` of each child frame in ``poses``."""
    msg = FrameTransforms()
    for child, pose in poses.items():
        t = msg.transforms.add(parent_frame_id=parent, child_frame_id=child)
        codec.set_ns(t.timestamp, stamp)
        t.translation.x, t.translation.y, t.translation.z = (float(v) for v in pose[:3, 3])
        w, x, y, z = quaternion_wxyz(pose[:3, :3])
        t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z = float(w), float(x), float(y), float(z)
    return msg


def object_states(
    poses: Mapping[str, Sequence[float]],
    stamp: int,
    frame_id: str = WORLD_FRAME,
    joints: Mapping[str, Mapping[str, float]] | None = None,
) -> Message:
    """Object poses given as x, y, z, qw, qx, qy, qz, with each part's articulation values (``joints``: part ->
    articulation name -> value)."""
    msg = ObjectStates(frame_id=frame_id)
    for name, pose in poses.items():
        obj = msg.objects.add(name=name)
        obj.joints.update({k: float(v) for k, v in (joints or {}).get(name, {}).items()})
        p, o = obj.pose.position, obj.pose.orientation
        p.x, p.y, p.z = (float(v) for v in pose[:3])
        o.w, o.x, o.y, o.z = (float(v) for v in pose[3:7])
    return stamped(msg, stamp)


def task_status(task_id: str, goal: Mapping[str, bool], stamp: int) -> Message:
    msg = TaskStatus(task_id=task_id, success=all(goal.values()))
    for predicate, value in goal.items():
        msg.predicates.add(predicate=predicate, value=bool(value))
    return stamped(msg, stamp)
