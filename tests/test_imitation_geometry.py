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


def test_of_a_symmetric_box_s_equal_fits_the_preferred_turn_wins():
    from roboreel.control.imitation.registration import tilt, turn_from

    rng = np.random.default_rng(3)
    box = trimesh.creation.box(extents=[0.10, 0.055, 0.035])  # a cream cheese box: the same turned half round
    source = np.asarray(trimesh.sample.sample_surface(box, 3000, seed=1)[0])
    rotation = Rotation.from_euler("z", 25, degrees=True)
    target = rotation.apply(np.asarray(trimesh.sample.sample_surface(box, 3000, seed=2)[0])) + np.array([0.3, 0.1, 0.0])
    target += rng.normal(0, 0.0005, target.shape)
    for expected in (25.0, 205.0):  # the box's turn, and the same box half a turn round
        want = Rotation.from_euler("z", expected, degrees=True)
        found = register(source, target, prefer=turn_from(want.as_matrix()))
        off = np.degrees((Rotation.from_matrix(found.transform[:3, :3]) * want.inv()).magnitude())
        assert off <= 3.0 and found.fitness > 0.8, (expected, off, found.fitness)
    upright = register(source, target, prefer=tilt)
    assert np.degrees(tilt(upright.transform)) <= 3.0, "a box standing on the table is not fitted on its side"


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


def test_keypoints_follow_an_object_too_fast_for_the_tracker_by_sampling_anew_in_its_mask():
    import cv2

    from roboreel.learn.orion.tracking import track_in_masks

    rng = np.random.default_rng(5)
    patch = _textured(rng, 24)
    # a small textured square on a flat background, sliding 1 px a frame, then leaping 40 px (a lift), sliding on
    corners = [(30 + t, 60) for t in range(6)] + [(75 + t, 40) for t in range(6)]
    frames, masks = [], []
    for x, y in corners:
        frame = np.full((128, 128), 90, dtype=np.uint8)
        frame[y : y + 24, x : x + 24] = patch
        mask = np.zeros((128, 128), dtype=bool)
        mask[y : y + 24, x : x + 24] = True
        frames.append(cv2.GaussianBlur(frame, (3, 3), 0))
        masks.append(mask)
    tracks = track_in_masks(frames, masks.__getitem__, 20)
    for t, mask in enumerate(masks):
        seen = tracks.pixels[t][tracks.visible[t]]
        assert len(seen) >= 5, f"frame {t}: the object is followed"
        assert mask[np.round(seen[:, 1]).astype(int), np.round(seen[:, 0]).astype(int)].all(), "only on its mask"
    first = tracks.visible[:, :20]  # the points sampled on the first frame do not survive the leap
    assert first[:6].all() and not first[6:].any()


def _graph(keyframe: int, clouds: dict[str, np.ndarray], contacts=(), closed: bool = False, held: str = ""):
    from roboreel.schemas import codec
    from roboreel.schemas.messages import ObjectGraph

    graph = ObjectGraph(keyframe=keyframe, frame=10 * keyframe)
    for name, cloud in clouds.items():
        graph.objects.add(name=name).points.CopyFrom(codec.tensor(cloud.astype(np.float32)))
    for a, b in [*contacts, *([(held, "hand")] if held else [])]:
        graph.contacts.add(a=a, b=b)
    graph.hand.closed = closed
    return graph


def _box(centre, size: float = 0.04, n: int = 200, seed: int = 0) -> np.ndarray:
    return np.asarray(centre) + np.random.default_rng(seed).uniform(-size / 2, size / 2, (n, 3))


def test_a_lift_and_a_carry_through_the_air_are_one_step_and_a_put_down_between_two_moves_is_two():
    from roboreel.control.imitation.steps import Step, steps

    basket = _box((0.4, 0.0, 0.05), 0.2)
    table, air, inside = _box((0.0, 0.0, 0.02)), _box((0.1, 0.0, 0.25)), _box((0.4, 0.0, 0.04))
    carried = [_graph(0, {"cube": table, "basket": basket}), _graph(1, {"cube": table, "basket": basket}, closed=True,
               held="cube"), _graph(2, {"cube": air, "basket": basket}, closed=True, held="cube"),
               _graph(3, {"cube": inside, "basket": basket}, [("cube", "basket")])]  # fmt: skip
    assert steps(carried) == [Step(1, "cube", "basket", carried=True, end=3)]
    assert steps(carried)[0].last == 3
    down = _box((0.2, 0.0, 0.02))  # set down on the table halfway: let go there, then a second move
    twice = [*carried[:2], _graph(2, {"cube": down, "basket": basket}), carried[3]]
    assert [(s.keyframe, s.last, s.reference) for s in steps(twice)] == [(1, 2, None), (2, 3, "basket")]


def _container(centre, size: float = 0.2, height: float = 0.1) -> np.ndarray:
    """A basket's surface: a floor and four walls."""
    half, t = size / 2, 0.005
    at = trimesh.transformations.translation_matrix
    parts = [trimesh.creation.box([size, size, t], at([0, 0, t / 2]))]
    for x, y, ex, ey in ((half, 0, t, size), (-half, 0, t, size), (0, half, size, t), (0, -half, size, t)):
        parts.append(trimesh.creation.box([ex, ey, height], at([x, y, height / 2])))
    points, _ = trimesh.sample.sample_surface(trimesh.util.concatenate(parts), 3000, seed=4)
    return np.asarray(points) + np.asarray(centre)


def test_a_target_the_video_hardly_saw_at_its_goal_is_carried_by_its_keypoints_into_the_moved_reference():
    from roboreel.control.imitation.step_motion import step_motion
    from roboreel.control.imitation.steps import Step

    basket = _container((0.4, 0.0, 0.0))
    cube, inside = _box((0.0, 0.0, 0.02)), _box((0.4, 0.0, 0.025))
    hidden = inside[inside[:, 2] > 0.04][:6]  # behind the wall: 6 points of its top face
    plan = [_graph(0, {"cube": cube, "basket": basket}), _graph(1, {"cube": hidden, "basket": basket},
            [("cube", "basket")])]  # fmt: skip
    step = Step(0, "cube", "basket", carried=True)
    observed = {"cube": _box((0.1, 0.3, 0.02), seed=5), "basket": _container((0.2, -0.3, 0.0))}
    motion = step_motion(plan, step, observed)
    goal = motion.poses[-1][:3, :3] @ cube.mean(axis=0) + motion.poses[-1][:3, 3]
    assert np.abs(goal[:2] - [0.2, -0.3]).max() < 0.06, f"in the moved basket, not where the cube was: {goal}"
    start = motion.poses[0][:3, :3] @ cube.mean(axis=0) + motion.poses[0][:3, 3]
    assert np.linalg.norm(start - observed["cube"].mean(axis=0)) < 0.005
    turn = Rotation.from_matrix(motion.poses[-1][:3, :3] @ motion.poses[0][:3, :3].T).magnitude()
    assert np.degrees(turn) < 30.0, "the basket fits turned half round as well: the cube is not turned in the hand"


def test_a_target_whose_start_fits_tipped_is_carried_turning_only_about_the_vertical():
    from roboreel.control.imitation import step_motion as motion_of
    from roboreel.control.imitation.steps import Step

    tipped = np.eye(4)
    tipped[:3, :3] = Rotation.from_euler("zyx", [30, 0, 20], degrees=True).as_matrix()  # a 20-degree misfit
    centre = np.array([0.0, 0.0, 0.02])
    goal = motion_of._about_vertical(np.eye(4), tipped, centre)
    turn = Rotation.from_matrix(goal[:3, :3] @ tipped[:3, :3].T)
    assert np.allclose(turn.as_rotvec()[:2], 0.0, atol=1e-9), "the turn on the way is about z alone"
    assert np.isclose(np.degrees(abs(turn.as_rotvec()[2])), 30.0, atol=3.0)
    assert np.allclose(goal[:3, :3] @ centre + goal[:3, 3], centre), "the goal's centre stays where it was"

    basket = _container((0.4, 0.0, 0.0))
    cube, inside = _box((0.0, 0.0, 0.02)), _box((0.4, 0.0, 0.03))
    plan = [_graph(0, {"cube": cube, "basket": basket}), _graph(1, {"cube": inside, "basket": basket},
            [("cube", "basket")])]  # fmt: skip
    tilt = Rotation.from_euler("x", 20, degrees=True)
    observed = {"cube": tilt.apply(_box((0.0, 0.0, 0.0), seed=5)) + np.array([0.1, 0.3, 0.02]), "basket": basket}
    poses = motion_of.step_motion(plan, Step(0, "cube", "basket", carried=True), observed).poses
    for pose in poses:
        relative = Rotation.from_matrix(pose[:3, :3] @ poses[0][:3, :3].T).as_rotvec()
        assert np.allclose(relative[:2], 0.0, atol=1e-6), "the hand is not tipped on the way"


def test_a_basket_that_seems_to_move_as_a_box_drops_in_is_no_step_when_the_hand_touches_only_the_box():
    from roboreel.control.imitation.steps import Step, steps

    basket, box = _box((0.4, 0.0, 0.05), 0.2), _box((0.4, 0.0, 0.04), seed=1)
    shifted = basket[basket[:, 1] > -0.02]  # the hand hid part of it: its visible points' centre moves 5 cm
    plan = [_graph(0, {"box": _box((0.0, 0.0, 0.02), seed=1), "basket": basket}, closed=True, held="box"),
            _graph(1, {"box": box, "basket": basket}, [("box", "basket")], held="box"),
            _graph(2, {"box": box + np.array([0.0, 0.0, -0.005]), "basket": shifted}, [("box", "basket")])]  # fmt: skip
    assert steps(plan) == [Step(0, "box", "basket", carried=True)], "the box into the basket, and no more"
    untouched = [_graph(0, {"box": box, "basket": basket}), _graph(1, {"box": box, "basket": shifted})]
    assert [s.target for s in steps(untouched)] == ["basket"], "touching nothing: the object that moves most"


def test_a_carry_too_low_over_a_containers_rim_is_raised_in_transit_only():
    from roboreel.control.imitation.step_motion import RIM, over_rim

    ring = np.array([(0.5 + 0.1 * np.cos(a), 0.1 * np.sin(a), 0.1) for a in np.linspace(0, 2 * np.pi, 60)])
    container = np.concatenate([ring, ring * [1, 1, 0]])  # its rim at 10 cm, its base on the table
    cube = _box((0.0, 0.0, 0.0))
    poses = np.repeat(np.eye(4)[None], 21, axis=0)
    poses[:, :3, 3] = np.linspace((0.0, 0.0, 0.03), (0.5, 0.0, 0.03), 21)  # straight across at 3 cm
    raised = over_rim(poses, cube, container)
    bottoms = np.array([(cube + p[:3, 3])[:, 2].min() for p in raised])
    assert np.allclose(raised[0], poses[0]) and np.allclose(raised[-1], poses[-1]), "the start and over the container"
    transit = (poses[:, 0, 3] > 0.05) & (poses[:, 0, 3] < 0.35)
    assert transit.any() and (bottoms[transit] >= 0.1 + RIM - 1e-9).all(), "clears the rim by the margin on the way"


def test_a_cube_in_a_basket_touches_it_though_the_wall_hides_its_bottom_and_one_beside_or_above_does_not():
    from roboreel.control.imitation.steps import contacts

    ring = np.array([(0.1 * np.cos(a), 0.1 * np.sin(a), z) for a in np.linspace(0, 2 * np.pi, 60)
                     for z in np.linspace(0.0, 0.1, 6)])  # fmt: skip
    top = np.array([(x, y, 0.05) for x in np.linspace(-0.02, 0.02, 5) for y in np.linspace(-0.02, 0.02, 5)])
    seen = {"basket": ring, "cube": top}  # only the cube's top shows above its floor: 7 cm from the wall
    assert contacts(seen, 0.02) == [("basket", "cube")], "in the basket"
    assert contacts({"basket": ring, "cube": top + np.array([0.2, 0.0, -0.03])}, 0.02) == [], "beside it on the table"
    assert contacts({"basket": ring, "cube": top + np.array([0.0, 0.0, 0.08])}, 0.02) == [], "held above its rim"
    assert contacts({"basket": ring[:6] * [1, 0, 1], "cube": top}, 0.02) == [], "a footprint seen edge-on holds none"


def test_the_fingers_close_across_a_mug_not_along_its_handle_and_on_a_cubes_faces_not_its_corners():
    from roboreel.control.imitation.grasp import centred, finger_turn, narrowest

    turn = np.deg2rad(30.0)
    handle = np.array([np.cos(turn), np.sin(turn)])
    body = [(0.032 * np.cos(a), 0.032 * np.sin(a), z) for a in np.linspace(0, 2 * np.pi, 48) for z in (0.02, 0.08)]
    loop = [(*(r * handle), z) for r in np.linspace(0.032, 0.06, 8) for z in np.linspace(0.02, 0.08, 5)]
    mug = np.array(body + loop) + np.array([0.4, -0.1, 0.0])
    across = narrowest(mug)
    assert abs(across.direction @ handle) < 0.1, "across the body, square to the handle"
    assert across.width < 0.068, "the body's width: fingers open to 8 cm take it"
    middle = centred(np.append(mug[:, :2].mean(axis=0), 0.05), across)
    assert np.linalg.norm(middle[:2] - [0.4, -0.1]) < np.linalg.norm(mug[:, :2].mean(axis=0) - [0.4, -0.1]) + 1e-9
    assert abs((middle[:2] - [0.4, -0.1]) @ across.direction) < 0.003, "centred on the body across the fingers"

    cube = Rotation.from_euler("z", 20, degrees=True).apply(_box((0.0, 0.0, 0.02), n=400))
    face = narrowest(cube)
    angle = np.rad2deg(np.arctan2(face.direction[1], face.direction[0])) % 90
    assert face.width < 0.042 and abs(angle - 20) < 6, "along a face's normal"
    assert narrowest(cube[:5]) is None, "too few points to say"

    fingers = np.array([0.0, -1.0, 0.0])  # the home TCP's closing axis
    assert np.isclose(abs(finger_turn(fingers, np.array([1.0, 0.0]))), np.pi / 2), "a quarter turn"
    assert np.isclose(finger_turn(fingers, np.array([0.0, 1.0])), 0.0), "the same axis either way: no turn"
    assert abs(finger_turn(fingers, np.array([np.sin(0.3), -np.cos(0.3)])) - 0.3) < 1e-9


def test_the_fingers_turn_off_a_box_s_narrowest_side_where_a_tall_carton_beside_it_leaves_a_finger_no_room():
    from roboreel.control.imitation.grasp import narrowest

    rng = np.random.default_rng(0)
    box = rng.uniform([-0.02, -0.03, 0.0], [0.02, 0.03, 0.05], (400, 3))  # narrowest across x: 4 cm
    assert abs(narrowest(box).direction[0]) > 0.99
    carton = rng.uniform([0.045, -0.03, 0.0], [0.1, 0.03, 0.2], (400, 3))  # 2.5 cm off its side across x
    room = narrowest(box, carton, height=0.02)
    assert abs(room.direction[1]) > 0.95 and room.width < 0.065, "across y (6 cm), both fingers clear"
    low = carton * np.array([1.0, 1.0, 0.05])  # a flat thing as near, under the fingertips: no obstacle
    assert abs(narrowest(box, low, height=0.02).direction[0]) > 0.99


def test_a_box_too_long_for_the_open_fingers_is_taken_across_its_narrow_side_even_beside_a_carton():
    from roboreel.control.imitation.grasp import WIDEST, narrowest

    rng = np.random.default_rng(1)
    box = rng.uniform([-0.05, -0.028, 0.0], [0.05, 0.028, 0.04], (400, 3))  # 10 cm x 5.5 cm: a cream cheese box
    carton = rng.uniform([-0.03, 0.06, 0.0], [0.03, 0.12, 0.2], (400, 3))  # a finger across y comes down near it
    across = narrowest(box, carton, height=0.02)
    assert abs(across.direction[1]) > 0.95 and across.width <= WIDEST, "across its 5.5 cm, not along its 10 cm"


def test_the_grasp_height_ignores_a_few_of_the_hands_pixels_on_top_of_a_colour_mask():
    from roboreel.control.imitation.grasp import grasp_point

    cube = _box((0.0, 0.0, 0.02), n=400)  # its top at 4 cm
    stray = np.array([[0.0, 0.0, 0.07], [0.01, 0.0, 0.072], [0.0, 0.01, 0.073]])  # the hand, in its mask
    grasp = grasp_point(_graph(0, {"cube": np.concatenate([cube, stray])}), "cube")
    assert 0.01 < grasp[2] < 0.03, "a finger's depth under the cube's own top (4 cm), not under the hand's (7 cm)"


def test_a_tcp_that_stops_just_short_of_its_waypoint_has_arrived_and_one_still_moving_or_far_has_not():
    from roboreel.control.imitation.executor import STALL_STEPS, PlanPolicy

    policy = PlanPolicy([_graph(k, {"cube": _box((0.0, 0.0, 0.02))}) for k in range(2)], {}, ("agentview",))
    policy._trail.extend(np.array([0.5, 0.0, 0.2 + 0.0001 * k]) for k in range(STALL_STEPS))  # sagging, still
    assert policy._stalled(0.012), "a centimetre short and still: as near as it gets"
    assert not policy._stalled(0.05), "5 cm short is not there, still or not"
    policy._trail.extend(np.array([0.5, 0.0, 0.2 + 0.003 * k]) for k in range(STALL_STEPS))
    assert not policy._stalled(0.012), "still on its way"


def test_a_plan_in_which_nothing_moves_says_so():
    from roboreel.control.imitation.executor import PlanPolicy

    still = [_graph(k, {"cube": _box((0.0, 0.0, 0.02))}) for k in range(3)]
    policy = PlanPolicy(still, {}, ("agentview",))
    assert policy.failure == "the plan has no step: no object moves between its keyframes"


def test_a_scene_matches_a_keyframe_by_the_contacts_of_the_objects_the_plan_moves():
    from roboreel.control.imitation.steps import matching_keyframe

    plan = [_graph(0, {}, []), _graph(1, {}, [("cube", "plate")])]
    bystanders = frozenset({frozenset({"mug", "bowl"})})  # two objects the plan never moves happen to touch
    assert matching_keyframe(plan, bystanders) is None
    assert matching_keyframe(plan, bystanders, frozenset({"cube", "plate"})) == 0
    assert matching_keyframe(plan, bystanders | {frozenset({"cube", "plate"})}, frozenset({"cube", "plate"})) == 1
    beside = [_graph(0, {}, [("cube", "milk")]), _graph(1, {}, [("cube", "milk"), ("cube", "plate")])]
    moved = frozenset({"cube", "plate"})
    assert matching_keyframe(beside, frozenset(), moved) == 0, "the cube stood by the milk in the video, not now"


def test_dense_optical_flow_carries_points_along_a_known_motion():
    import cv2

    from roboreel.learn.orion.tracking import flow, sample_keypoints

    scene = _textured(np.random.default_rng(6), 256)
    shifts = [(1.5 * t, 0.8 * t) for t in range(8)]
    frames = [cv2.warpAffine(scene, np.float32([[1, 0, dx], [0, 1, dy]]), (256, 256)) for dx, dy in shifts]
    mask = np.zeros((256, 256), dtype=bool)
    mask[60:180, 60:180] = True
    points = sample_keypoints(frames[0], mask, 40)
    carried = flow(frames, points)
    expected = points[None] + np.asarray(shifts, dtype=np.float32)[:, None]
    assert carried.visible.all()
    assert np.median(np.abs(carried.pixels - expected)) < 0.5 and np.abs(carried.pixels - expected).max() < 2.0


def test_arc_fractions_end_at_one_exactly_whatever_the_rounding():
    from roboreel.control.imitation.warp import arc_fraction

    rng = np.random.default_rng(7)
    for _ in range(200):
        fraction = arc_fraction(np.cumsum(rng.uniform(0, 0.1, (37, 3)), axis=0))
        assert fraction[0] == 0.0 and fraction[-1] == 1.0 and (np.diff(fraction) >= 0).all()


def test_a_cloud_too_small_to_register_is_a_failed_fit_not_an_error():
    cube = trimesh.creation.box((0.05, 0.05, 0.05)).sample(500, seed=0)
    result = register(cube[:4], cube)
    assert result.fitness == 0.0 and np.allclose(result.transform, np.eye(4))
