"""Keypoints on the task's objects, tracked through a video and lifted into 3-D.

Points are sampled inside an object's mask on the first frame (OpenCV's corners, where the
texture lets a tracker hold on, topped up with points spread over the mask), then followed
frame to frame by OpenCV's pyramidal Lucas-Kanade. Each step is checked forward and back: a
point tracked to the next frame and back again must land within ``fb_error`` pixels of where it
started, else it is lost from then on (an occlusion, a point slipping off the object's edge).
With depth and the intrinsics each tracked pixel becomes a point in the camera's frame, or in
the world's with the camera's pose.

Given the object's mask at every frame (the simulator's, or propagated), a point off its mask is
lost too, and where fewer than half of the points are still on the object new ones are sampled
in its mask there and followed on: a small object lifted fast leaves the tracker's window (its
points stay behind on the table) within a few frames, and without new points its carry would be
a blank in its track.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

#: Lucas-Kanade's window and pyramid: three levels follow a few pixels a frame at 128-480 px, and a fourth would let a
#: hand entering a quarter of the image drag points far from it (its coarsest window spans most of the frame).
LK = {"winSize": (15, 15), "maxLevel": 2, "criteria": (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)}
#: Farnebäck's settings: OpenCV's documented example (three levels, halving, a 15 px window)
FARNEBACK = {"pyr_scale": 0.5, "levels": 3, "winsize": 15, "iterations": 3, "poly_n": 5, "poly_sigma": 1.2, "flags": 0}


@dataclass(frozen=True)
class Tracks:
    pixels: np.ndarray  # (frames, points, 2) x, y in pixels (the last good position once lost)
    visible: np.ndarray  # (frames, points) bool: tracked at that frame


def sample_keypoints(gray: np.ndarray, mask: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """Up to ``count`` pixels (x, y) inside ``mask`` of the first frame ``gray`` (H, W uint8): corners first, then
    points drawn evenly from the rest of the mask."""
    mask = np.asarray(mask, dtype=bool)
    corners = cv2.goodFeaturesToTrack(gray, count, 0.01, 3, mask=mask.astype(np.uint8) * 255)
    points = [] if corners is None else [tuple(c) for c in corners.reshape(-1, 2)]
    ys, xs = np.nonzero(mask)
    if len(points) < count and len(xs):
        rng = np.random.default_rng(seed)
        pick = rng.choice(len(xs), size=min(count - len(points), len(xs)), replace=False)
        points += [(float(xs[i]), float(ys[i])) for i in sorted(pick)]
    return np.asarray(points, dtype=np.float32).reshape(-1, 2)


def track(frames: list[np.ndarray], points: np.ndarray, fb_error: float = 1.0) -> Tracks:
    """``points`` (N, 2) of the first of ``frames`` (grey uint8 images) followed through all of them."""
    n = len(points)
    pixels = np.zeros((len(frames), n, 2), dtype=np.float32)
    visible = np.zeros((len(frames), n), dtype=bool)
    pixels[0], visible[0] = points, True
    for t in range(1, len(frames)):
        alive = visible[t - 1]
        pixels[t] = pixels[t - 1]
        if not alive.any():
            continue
        start = pixels[t - 1][alive].reshape(-1, 1, 2)
        ahead, ok, _ = cv2.calcOpticalFlowPyrLK(frames[t - 1], frames[t], start, None, **LK)
        back, ok_back, _ = cv2.calcOpticalFlowPyrLK(frames[t], frames[t - 1], ahead, None, **LK)
        error = np.linalg.norm(back.reshape(-1, 2) - start.reshape(-1, 2), axis=1)
        kept = ok.ravel().astype(bool) & ok_back.ravel().astype(bool) & (error < fb_error)
        index = np.flatnonzero(alive)
        pixels[t, index[kept]] = ahead.reshape(-1, 2)[kept]
        visible[t, index[kept]] = True
    return Tracks(pixels, visible)


def on_mask(mask: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """(N,): which ``pixels`` (N, 2) lie on ``mask`` (H, W): the pixel their depth is read at (a point beside an
    object's edge would read the depth of what is behind it)."""
    mask = np.asarray(mask, dtype=bool)
    cols, rows = np.round(pixels[:, 0]).astype(int), np.round(pixels[:, 1]).astype(int)
    inside = (cols >= 0) & (cols < mask.shape[1]) & (rows >= 0) & (rows < mask.shape[0])
    on = np.zeros(len(pixels), dtype=bool)
    on[inside] = mask[rows[inside], cols[inside]]
    return on


def flow(frames: list[np.ndarray], points: np.ndarray) -> Tracks:
    """``points`` (N, 2) of the first of ``frames`` carried through them by dense optical flow (OpenCV's
    Farnebäck), the dense-correspondence baseline to tracked keypoints: each point moves by the flow at its pixel,
    and is never lost by the flow itself (only by leaving the image)."""
    n = len(points)
    pixels = np.zeros((len(frames), n, 2), dtype=np.float32)
    visible = np.zeros((len(frames), n), dtype=bool)
    pixels[0], visible[0] = points, True
    height, width = frames[0].shape
    for t in range(1, len(frames)):
        field = cv2.calcOpticalFlowFarneback(frames[t - 1], frames[t], None, **FARNEBACK)
        cols = np.clip(np.round(pixels[t - 1, :, 0]).astype(int), 0, width - 1)
        rows = np.clip(np.round(pixels[t - 1, :, 1]).astype(int), 0, height - 1)
        pixels[t] = pixels[t - 1] + field[rows, cols]
        inside = (
            (pixels[t, :, 0] >= 0) & (pixels[t, :, 0] < width) & (pixels[t, :, 1] >= 0) & (pixels[t, :, 1] < height)
        )
        visible[t] = visible[t - 1] & inside
    return Tracks(pixels, visible)


#: How a tracker follows points through frames (``track``: Lucas-Kanade, ``flow``: Farnebäck).
Follow = Callable[[list[np.ndarray], np.ndarray], Tracks]


def track_in_masks(
    frames: list[np.ndarray], mask_at: Callable[[int], np.ndarray], count: int, seed: int = 0, follow: Follow = track
) -> Tracks:
    """Keypoints of the object whose mask at frame t is ``mask_at(t)``: ``count`` sampled on the first frame that
    shows it and followed (by ``follow``) on its mask, more sampled wherever fewer than half of the last ones are
    still on it."""
    blocks, start = [], 0
    while start < len(frames):
        points = sample_keypoints(frames[start], mask_at(start), count, seed + start)
        if not len(points):  # the object is out of view here
            start += 1
            continue
        found = follow(frames[start:], points)
        pixels = np.concatenate([np.repeat(found.pixels[:1], start, axis=0), found.pixels])
        visible = np.zeros((len(frames), len(points)), dtype=bool)
        for t in range(start, len(frames)):
            visible[t] = found.visible[t - start] & on_mask(mask_at(t), found.pixels[t - start])
        blocks.append(Tracks(pixels, visible))
        below = np.flatnonzero(visible.sum(axis=1)[start + 1 :] < max(1, len(points) // 2))
        if not len(below):
            break
        start += 1 + int(below[0])
    if not blocks:
        return Tracks(np.zeros((len(frames), 0, 2), np.float32), np.zeros((len(frames), 0), dtype=bool))
    pixels = np.concatenate([b.pixels for b in blocks], axis=1)
    return Tracks(pixels, np.concatenate([b.visible for b in blocks], axis=1))


def back_project(
    pixels: np.ndarray, depth_mm: np.ndarray, matrix: np.ndarray, camera_pose: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) metres and (N,) bool (a depth reading there): ``pixels`` (N, 2) lifted with the depth image (H, W
    millimetres, 0 = none) and the intrinsics ``matrix``, in the camera's frame (OpenCV axes) or, with its 4x4
    ``camera_pose`` (camera to world), in the world's."""
    h, w = depth_mm.shape
    cols = np.clip(np.rint(pixels[:, 0]).astype(int), 0, w - 1)
    rows = np.clip(np.rint(pixels[:, 1]).astype(int), 0, h - 1)
    z = depth_mm[rows, cols].astype(np.float64) / 1000.0
    x = (pixels[:, 0] - matrix[0, 2]) / matrix[0, 0] * z
    y = (pixels[:, 1] - matrix[1, 2]) / matrix[1, 1] * z
    points = np.stack([x, y, z], axis=1)
    if camera_pose is not None:
        points = points @ camera_pose[:3, :3].T + camera_pose[:3, 3]
    return points, z > 0
