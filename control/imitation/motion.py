"""An object's rigid motion from its keypoints' paths: an SE(3) pose at every step of a warped trajectory.

Each step's pose is found in two stages, as ORION does: the rotation first, from the keypoints
about their centre (the orthogonal Procrustes problem, solved by an SVD, its reflection
removed), then the translation that carries the rotated centre onto the step's centre. A
keypoint lost at a step (NaN) does not count at it; a step keeps the last pose when fewer than
three keypoints are left.
"""

from __future__ import annotations

import numpy as np


def rigid(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(4, 4): the rotation and translation taking points ``source`` (N, 3) closest onto ``target`` (N, 3)."""
    a_centre, b_centre = source.mean(axis=0), target.mean(axis=0)
    u, _, vt = np.linalg.svd((source - a_centre).T @ (target - b_centre))
    flip = np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))])
    rotation = vt.T @ flip @ u.T
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rotation, b_centre - rotation @ a_centre
    return pose


def poses_along(paths: np.ndarray) -> np.ndarray:
    """(T, 4, 4): the object's pose at each step of ``paths`` (T, N, 3) relative to the first step's."""
    poses = np.repeat(np.eye(4)[None], len(paths), axis=0)
    start = paths[0]
    for t in range(1, len(paths)):
        ok = np.isfinite(paths[t]).all(axis=1) & np.isfinite(start).all(axis=1)
        poses[t] = rigid(start[ok], paths[t][ok]) if ok.sum() >= 3 else poses[t - 1]
    return poses
