"""The table's plane in a point cloud (RANSAC), and the rotation that makes it level.

ORION's object graphs are compared across videos and observations filmed from anywhere: with
each cloud turned so the table's normal is +z, "above", "on" and "lifted" mean the same in
every one. open3d's RANSAC fits the plane; its normal is flipped, if need be, toward the camera
that filmed it, or toward the side most off-plane points are on (the objects stand on the table,
not under it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .pointclouds import cloud, open3d


@dataclass(frozen=True)
class Plane:
    normal: np.ndarray  # (3,) unit, pointing to the objects' side
    offset: float  # normal . x + offset = 0 on the plane
    inliers: np.ndarray  # indices of the points on it

    def levelling(self) -> np.ndarray:
        """(3, 3): the rotation taking ``normal`` to +z (the shortest one)."""
        z = np.array([0.0, 0.0, 1.0])
        axis = np.cross(self.normal, z)
        sin, cos = np.linalg.norm(axis), float(self.normal @ z)
        if sin < 1e-12:
            return np.eye(3) if cos > 0 else np.diag([1.0, -1.0, -1.0])
        k = axis / sin
        skew = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        return np.eye(3) + sin * skew + (1 - cos) * skew @ skew


def table_plane(points: np.ndarray, distance: float = 0.005, seed: int = 0, above: np.ndarray | None = None) -> Plane:
    """The dominant plane of ``points`` (N, 3) metres: points within ``distance`` of it are on it. Its normal points
    to ``above`` (a point on the objects' side, such as the camera that filmed the table), else to the side most
    points off the plane are on."""
    o3d = open3d()
    o3d.utility.random.seed(seed)
    model, inliers = cloud(points).segment_plane(distance, 3, 1000)
    normal, offset = np.asarray(model[:3], dtype=np.float64), float(model[3])
    scale = np.linalg.norm(normal)
    normal, offset = normal / scale, offset / scale
    others = np.delete(np.asarray(points), inliers, axis=0)
    side = float(np.asarray(above) @ normal + offset) if above is not None else np.median(others @ normal + offset)
    if (above is not None or len(others)) and side < 0:
        normal, offset = -normal, -offset
    return Plane(normal, offset, np.asarray(inliers, dtype=np.int64))
