"""Cameras: where they are, and RGB / metric depth / segmentation images with calibration.

Each camera renders RGB (uint8), depth in metres (float32, MuJoCo's linearised depth) and
segmentation as the id of the *part* (object or fixture) each pixel shows, 0 for the
robot and background, so a policy or a video-imitation pipeline can ask "where is the
bowl" without a vision model. Intrinsics follow from MuJoCo's vertical field of view;
extrinsics are the camera's pose in the world (OpenCV convention: +z forward, +y down).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

CAMERA_NAMES = ("agentview", "eye_in_hand", "side")
FOVY = 45.0


_UP = np.array([0.0, 0.0, 1.0])


def look_at_quat(eye: np.ndarray, target: np.ndarray, up: np.ndarray = _UP) -> np.ndarray:
    """MuJoCo camera orientation (w, x, y, z) looking from ``eye`` at ``target`` (cameras look along -z)."""
    forward = target - eye
    forward = forward / np.linalg.norm(forward)
    right = np.cross(forward, up)
    right = right / np.linalg.norm(right)
    true_up = np.cross(right, forward)
    rot = np.column_stack([right, true_up, -forward])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.flatten())
    return quat


def add_cameras(spec: mujoco.MjSpec, hand_body: str, look_at: np.ndarray, jitter: np.ndarray | None = None) -> None:
    """Add agentview (front, facing the robot), side and eye_in_hand; ``jitter`` rotates the fixed ones (rad)."""
    # From where they look at: a floor scene's cameras stand as far above the floor as a table scene's above the table.
    placements = {"agentview": np.array([1.0, 0.0, 0.65]), "side": np.array([0.05, 1.0, 0.55])}
    for name, offset in placements.items():
        eye = look_at + offset
        if jitter is not None:
            eye = look_at + _rotate_z(eye - look_at, float(jitter[0])) + np.array([0, 0, jitter[1]])
        spec.worldbody.add_camera(name=name, pos=eye.tolist(), quat=look_at_quat(eye, look_at).tolist(), fovy=FOVY)
    hand = spec.body(hand_body)
    # Looking out along the fingers (hand +z), image up toward the hand's +x.
    hand.add_camera(name="eye_in_hand", pos=[0.05, 0.0, 0.0], quat=[0.0, 0.7071068, 0.7071068, 0.0], fovy=75.0)


def _rotate_z(vec: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([c * vec[0] - s * vec[1], s * vec[0] + c * vec[1], vec[2]])


@dataclass(frozen=True)
class CameraFrame:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres
    segmentation: np.ndarray  # (H, W) int32 part ids, 0 = none
    intrinsics: np.ndarray  # 3x3 K
    extrinsics: np.ndarray  # 4x4 camera-to-world (OpenCV axes)


def intrinsics(model: mujoco.MjModel, camera: str, width: int, height: int) -> np.ndarray:
    fovy = np.deg2rad(model.camera(camera).fovy[0])
    f = 0.5 * height / np.tan(fovy / 2)
    return np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])


def extrinsics(data: mujoco.MjData, camera: str) -> np.ndarray:
    """Camera-to-world pose with OpenCV axes (MuJoCo's camera looks along -z with +y up)."""
    cam = data.camera(camera)
    pose = np.eye(4)
    pose[:3, :3] = cam.xmat.reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
    pose[:3, 3] = cam.xpos
    return pose


class CameraRig:
    """Renders the scene's cameras; one offscreen context per image size."""

    def __init__(self, model: mujoco.MjModel, size: int, geom_part_ids: np.ndarray) -> None:
        self.model = model
        self.size = size
        self._renderer = mujoco.Renderer(model, size, size)
        self._geom_part_ids = geom_part_ids  # geom id -> part id (0 for robot/background)

    def render(self, data: mujoco.MjData, camera: str) -> CameraFrame:
        r = self._renderer
        r.update_scene(data, camera=camera)
        rgb = r.render().copy()
        r.enable_depth_rendering()
        r.update_scene(data, camera=camera)
        depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        r.update_scene(data, camera=camera)
        seg = r.render()
        r.disable_segmentation_rendering()
        geom_ids, obj_types = seg[..., 0], seg[..., 1]
        is_geom = (obj_types == int(mujoco.mjtObj.mjOBJ_GEOM)) & (geom_ids >= 0)
        parts = np.zeros(geom_ids.shape, dtype=np.int32)
        parts[is_geom] = self._geom_part_ids[geom_ids[is_geom]]
        return CameraFrame(
            rgb, depth, parts, intrinsics(self.model, camera, self.size, self.size), extrinsics(data, camera)
        )

    def close(self) -> None:
        self._renderer.close()
