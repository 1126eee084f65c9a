"""Keyframes of a video: where the motion of the tracked keypoints changes (a grasp, a release, a contact).

Per frame, the keypoints' motion is summarised by a few statistics of their speeds (mean,
median, the 90th percentile and the share that moves), which change together when an object
is picked up or put down. ``ruptures``' kernel change-point detection (RBF kernel) cuts that
signal; the keyframes are the first frame, each change point and the last frame. A keypoint
lost by the tracker at a frame does not count at it.
"""

from __future__ import annotations

import numpy as np
import ruptures

#: Speeds (per frame, in the tracks' units) above this count as moving.
MOVING = 1e-3


def motion_statistics(tracks: np.ndarray, visible: np.ndarray | None = None) -> np.ndarray:
    """(frames - 1, 4): per step between frames, the keypoints' mean, median and 90th-percentile speed and the share
    that moves; ``tracks`` is (frames, points, dims), ``visible`` (frames, points) whether each was tracked."""
    tracks = np.asarray(tracks, dtype=np.float64)
    speed = np.linalg.norm(np.diff(tracks, axis=0), axis=-1)  # (frames - 1, points)
    seen = np.ones(speed.shape, dtype=bool) if visible is None else visible[1:] & visible[:-1]
    rows = []
    for s, ok in zip(speed, seen, strict=True):
        v = s[ok] if ok.any() else np.zeros(1)
        rows.append([v.mean(), np.median(v), np.percentile(v, 90), (v > MOVING).mean()])
    return np.asarray(rows)


def keyframes(
    tracks: np.ndarray, visible: np.ndarray | None = None, penalty: float = 5.0, min_gap: int = 5
) -> list[int]:
    """The keyframes (frame indices, sorted, the first and last included) of ``tracks`` (frames, points, dims);
    ``penalty`` is the change-point detection's (higher: fewer), ``min_gap`` the fewest frames between two."""
    stats = motion_statistics(tracks, visible)
    if len(stats) < 2 * min_gap:
        return [0, len(tracks) - 1]
    scale = stats.std(axis=0)
    signal = (stats - stats.mean(axis=0)) / np.where(scale > 1e-12, scale, 1.0)
    ends = ruptures.KernelCPD(kernel="rbf", min_size=min_gap).fit(signal).predict(pen=penalty)
    # a change at step boundary b (between frames b and b + 1 of the speed signal) is frame b
    cuts = [int(b) for b in ends[:-1]]
    return [0, *cuts, len(tracks) - 1]
