"""ORION's geometry on known answers: keyframes at planted contact changes, registration of a known rigid motion,
trajectory warping onto a new start and goal, the table plane levelled."""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from roboreel.control.imitation.plane import table_plane
from roboreel.control.imitation.registration import register
from roboreel.control.imitation.warp import warp
from roboreel.learn.orion.keyframes import keyframes


def _track(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """90 frames of 30 keypoints on a block: still, carried by the hand from frame 25 (the grasp), still on the
    table from frame 55 (the release), pushed from frame 75. The tracker loses a few points now and then."""
    changes = [25, 55, 75]
    velocity = np.zeros((90, 3))
    velocity[25:55] = [0.004, 0.002, 0.003]
    velocity[75:] = [-0.003, 0.001, 0.0]
    centre = np.cumsum(velocity, axis=0)
    offsets = rng.uniform(-0.02, 0.02, (30, 3))
    tracks = centre[:, None, :] + offsets[None] + rng.normal(0, 1e-4, (90, 30, 3))
    visible = rng.random((90, 30)) > 0.05
    return tracks, visible, changes


def test_keyframes_fall_on_the_planted_contact_changes():
    tracks, visible, changes = _track(np.random.default_rng(0))
    found = keyframes(tracks, visible)
    assert found[0] == 0 and found[-1] == 89
    inner = found[1:-1]
    assert len(inner) == len(changes), found
    assert all(abs(f - c) <= 1 for f, c in zip(inner, changes, strict=True)), found


def test_a_still_video_has_no_keyframe_inside():
    tracks = np.zeros((40, 10, 3)) + np.random.default_rng(1).normal(0, 1e-5, (40, 10, 3))
    assert keyframes(tracks) == [0, 39]


def _mug_cloud(rng: np.random.Generator) -> np.ndarray:
    """Points on a mug-like mesh, with no symmetry a registration could confuse: a cup and a handle."""
    cup = trimesh.creation.annulus(r_min=0.035, r_max=0.04, height=0.09)
    base = trimesh.creation.cylinder(radius=0.04, height=0.008)
    base.apply_translation([0, 0, -0.045])
    handle = trimesh.creation.box(extents=[0.03, 0.012, 0.05])
    handle.apply_translation([0.052, 0, 0.005])
    mesh = trimesh.util.concatenate([cup, base, handle])
    points, _ = trimesh.sample.sample_surface(mesh, 4000, seed=int(rng.integers(1 << 31)))
    return np.asarray(points)


def test_registration_recovers_a_known_rigid_motion_within_5_mm_and_2_degrees():
    rng = np.random.default_rng(2)
    source = _mug_cloud(rng)
    rotation = Rotation.from_euler("zyx", [70, 10, -5], degrees=True)
    translation = np.array([0.12, -0.05, 0.02])
    target = rotation.apply(_mug_cloud(rng)) + translation + rng.normal(0, 0.0005, (4000, 3))  # resampled, noisy
    found = register(source, target)
    angle = np.degrees((Rotation.from_matrix(found.transform[:3, :3]) * rotation.inv()).magnitude())
    moved = source @ found.transform[:3, :3].T + found.transform[:3, 3]
    error = np.linalg.norm(moved - (rotation.apply(source) + translation), axis=1).mean()
    assert angle <= 2.0 and error <= 0.005, (angle, error)
    assert np.linalg.norm(found.transform[:3, 3] - translation) <= 0.005
    assert found.fitness > 0.8


def test_warping_maps_the_start_and_the_goal_exactly_and_keeps_a_translated_path():
    t = np.linspace(0, 1, 50)
    path = np.stack([t, np.sin(3 * t) * 0.1, 0.2 * t * (1 - t)], axis=1)
    start, goal = np.array([0.3, -0.2, 0.05]), np.array([0.5, 0.4, 0.1])
    warped = warp(path, start, goal)
    assert np.array_equal(warped[0], start) and np.array_equal(warped[-1], goal)
    shift = np.array([0.1, 0.2, -0.05])
    np.testing.assert_allclose(warp(path, path[0] + shift, path[-1] + shift), path + shift, atol=1e-12)
    assert np.abs(np.diff(warped, axis=0)).max() < 0.05, "no jump between the ends"


def test_the_table_plane_is_found_and_levelled():
    rng = np.random.default_rng(3)
    table = np.c_[rng.uniform(-0.4, 0.4, (3000, 2)), rng.normal(0, 0.001, 3000)]
    objects = np.c_[rng.uniform(-0.1, 0.1, (500, 2)), rng.uniform(0.02, 0.12, 500)]  # standing on it
    tilt = Rotation.from_euler("xy", [25, -15], degrees=True)
    points = tilt.apply(np.concatenate([table, objects])) + np.array([0.0, 0.0, 0.7])
    plane = table_plane(points)
    on = np.isin(np.arange(len(points)), plane.inliers)
    assert on[:3000].mean() > 0.97 and on[3000:].mean() < 0.05, "the table's points, not the objects'"
    level = points @ plane.levelling().T
    np.testing.assert_allclose(plane.levelling() @ plane.normal, [0, 0, 1], atol=1e-9)
    assert level[:3000, 2].std() < 0.002, "the table is level"
    assert np.median(level[3000:, 2]) > np.median(level[:3000, 2]), "the objects stand above it"


def _textured(rng: np.random.Generator, size: int = 128) -> np.ndarray:
    import cv2

    noise = rng.integers(0, 255, (size // 4, size // 4), dtype=np.uint8)
    return cv2.GaussianBlur(cv2.resize(noise, (size, size), interpolation=cv2.INTER_CUBIC), (3, 3), 0)


def test_keypoints_are_tracked_through_a_known_motion_and_lost_when_covered():
    import cv2

    from roboreel.learn.orion.tracking import sample_keypoints, track

    rng = np.random.default_rng(4)
    scene = _textured(rng, 256)
    shifts = [(1.5 * t, 0.8 * t) for t in range(12)]  # pixels: the object slides right and down
    frames = [cv2.warpAffine(scene, np.float32([[1, 0, dx], [0, 1, dy]]), (256, 256)) for dx, dy in shifts]
    for t in range(8, 12):  # a hand covers the top-left quarter from frame 8 on
        frames[t][:110, :110] = 40
    mask = np.zeros((256, 256), dtype=bool)
    mask[40:200, 40:200] = True
    points = sample_keypoints(frames[0], mask, 60)
    assert len(points) == 60 and mask[points[:, 1].astype(int), points[:, 0].astype(int)].all()
    tracks = track(frames, points)
    expected = points[None] + np.asarray(shifts, dtype=np.float32)[:, None]
    seen = tracks.visible
    assert seen[:8].all(), "nothing lost before the hand comes"
    assert np.abs(tracks.pixels[seen] - expected[seen]).max() < 0.3, "within a third of a pixel"
    covered = (expected[8, :, 0] < 105) & (expected[8, :, 1] < 105)
    assert covered.any() and not seen[8:, covered].any(), "the covered points are lost, not dragged along"
    far = (expected[11, :, 0] > 140) | (expected[11, :, 1] > 140)  # clear of the hand and its edge
    assert far.sum() > 10 and seen[11, far].mean() > 0.9, "the others are still tracked"


def test_back_projection_lifts_pixels_onto_a_known_plane():
    from roboreel.learn.orion.tracking import back_project

    k = np.array([[100.0, 0, 64], [0, 100.0, 64], [0, 0, 1]])
    depth = np.full((128, 128), 800, dtype=np.uint16)  # a wall 0.8 m away
    depth[:, :10] = 0  # no reading
    pixels = np.array([[64.0, 64.0], [114.0, 64.0], [64.0, 14.0], [5.0, 64.0]])
    pose = np.eye(4)
    pose[:3, 3] = [0.1, 0.0, 1.0]
    points, ok = back_project(pixels, depth, k, pose)
    np.testing.assert_allclose(points[:3], [[0.1, 0, 1.8], [0.5, 0, 1.8], [0.1, -0.4, 1.8]], atol=1e-9)
    assert ok.tolist() == [True, True, True, False]
