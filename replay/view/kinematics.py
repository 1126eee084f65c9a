"""A URDF joint's transform at many values at once, in numpy.

rerun's URDF loader parses the joints and ``UrdfJoint.compute_transform_columns`` gives the
same transforms, but one value at a time through Python lists (about 25 µs per joint state
for a Panda); an episode holds tens of thousands of joint states. The joint's origin and
axis come from rerun's parsed URDF; only the composition ``origin * motion(value)`` is done
here, for the joint types an arm has (revolute, continuous, prismatic).
"""

from __future__ import annotations

import numpy as np
from rerun.urdf import UrdfJoint

MOVING = ("revolute", "continuous", "prismatic")


def rpy_quaternion(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's fixed-axis roll, pitch, yaw as a quaternion (x, y, z, w)."""
    (cr, cp, cy), (sr, sp, sy) = np.cos(np.array([roll, pitch, yaw]) / 2), np.sin(np.array([roll, pitch, yaw]) / 2)
    return np.array([
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ])  # fmt: skip


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products of quaternions (x, y, z, w), broadcast over rows."""
    ax, ay, az, aw = np.moveaxis(np.asarray(a), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b), -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)  # fmt: skip


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors ``v`` (rows) rotated by the unit quaternion ``q`` (x, y, z, w)."""
    u, w = q[:3], q[3]
    t = 2 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def joint_transforms(joint: UrdfJoint, values: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Translations (n, 3) and quaternions (n, 4, xyzw) of the child link in the parent's frame at each value;
    None for a joint type this does not move (fixed joints are posed once by the URDF loader)."""
    if joint.joint_type not in MOVING:
        return None
    values = np.asarray(values, dtype=float)
    origin = np.asarray(joint.origin_xyz, dtype=float)
    turn = rpy_quaternion(*joint.origin_rpy)
    axis = np.asarray(joint.axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    if joint.joint_type == "prismatic":
        translations = origin + rotate(turn, values[:, None] * axis)
        return translations, np.broadcast_to(turn, (len(values), 4)).copy()
    half = values[:, None] / 2
    motion = np.concatenate([np.sin(half) * axis, np.cos(half)], axis=1)
    return np.broadcast_to(origin, (len(values), 3)).copy(), multiply(turn, motion)
