"""A demonstrated trajectory bent onto a new start and a new goal, keeping its shape in between.

ORION moves each keypoint of the target object the way the video moved it, but from where the
object is now to where the reference object says it should end. The offset at the start and the
offset at the goal are blended along the path by its arc length, so the warped path begins
exactly at the new start, ends exactly at the new goal, and a path whose start and goal moved
by the same amount is the same path translated.
"""

from __future__ import annotations

import numpy as np


def arc_fraction(path: np.ndarray) -> np.ndarray:
    """(K,): how far along ``path`` (K, D) each point is, from 0 at the first to 1 at the last (by index when
    the path does not move)."""
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    total = steps.sum()
    if total <= 1e-12:
        return np.linspace(0.0, 1.0, len(path))
    fraction = np.concatenate([[0.0], np.cumsum(steps) / total])
    fraction[-1] = 1.0  # exactly: a cumulative sum can end a rounding past it, which an interpolation refuses
    return np.clip(fraction, 0.0, 1.0)


def warp(path: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """``path`` (K, D) moved so that it starts at ``start`` and ends at ``goal`` (each (D,)), exactly."""
    path = np.asarray(path, dtype=np.float64)
    w = arc_fraction(path)[:, None]
    warped = path + (1 - w) * (np.asarray(start) - path[0]) + w * (np.asarray(goal) - path[-1])
    warped[0], warped[-1] = start, goal  # exact, not within rounding
    return warped
