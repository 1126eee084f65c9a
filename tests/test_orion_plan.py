"""ORION's plan built from a real simulated video: keyframes where the cube is picked and placed, object clouds in
the table's frame, contacts that change, and the plan through its sidecar."""

from __future__ import annotations

import numpy as np
import pytest

from roboreel.cli.main import main as reel
from roboreel.learn.orion.plan import build_plan
from roboreel.learn.orion.video import VideoError, read_video
from roboreel.replay.index import episodes_in
from roboreel.schemas import codec, plan


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    out = tmp_path_factory.mktemp("video")
    assert reel(["record-video", "--source", "sim:pick_place_cube", "--out", str(out), "--frames", "40"]) == 0
    return read_video(episodes_in(out)[0])


def _cloud(graph, name: str) -> np.ndarray:
    return codec.array(next(o for o in graph.objects if o.name == name).points)


def test_the_plan_has_a_keyframe_at_the_grasp_and_the_release_and_the_contacts_change(video):
    graphs = build_plan(video)
    frames = [g.frame for g in graphs]
    assert frames[0] == 0 and frames[-1] == len(video.stamps) - 1 and len(graphs) >= 4, frames
    first, last = graphs[0], graphs[-1]
    assert [o.name for o in first.objects] == ["cube_1", "plate_1"], "the task's objects, not the table"
    contacts = [[(c.a, c.b) for c in g.contacts] for g in graphs]
    assert contacts[0] == [] and contacts[-1] == [("cube_1", "plate_1")], contacts
    start, end, plate = _cloud(first, "cube_1"), _cloud(last, "cube_1"), _cloud(last, "plate_1")
    assert np.linalg.norm(start[:, :2].mean(0) - plate[:, :2].mean(0)) > 0.1, "the cube starts away from the plate"
    assert np.linalg.norm(end[:, :2].mean(0) - plate[:, :2].mean(0)) < 0.03, "and ends on it"
    assert 0.0 < np.median(plate[:, 2]) < 0.03, "the table's frame: z = 0 on its surface, +z up"
    assert end[:, 2].mean() > plate[:, 2].mean(), "the cube on top of the plate"
    grasp = next(g for g in graphs if ("cube_1", "hand") in contacts[g.keyframe])
    assert grasp.hand.closed and len(codec.array(grasp.hand.contacts)) > 0, "the hand holds the cube it carries"
    assert not first.hand.closed and not last.hand.closed and not len(codec.array(last.hand.contacts))
    moving = [codec.array(p.trajectory) for p in grasp.points if p.object == "cube_1"]
    span = graphs[grasp.keyframe + 1].frame - grasp.frame + 1
    assert moving and all(len(t) == span for t in moving), "every keypoint's path on the frames' timeline"
    travelled = [np.linalg.norm(t[np.isfinite(t).all(1)][-1] - t[0]) for t in moving]
    assert max(travelled) > 0.1, "keypoints carried with the cube"
    colours = codec.array(first.objects[0].colors)
    assert colours.shape == start.shape and colours[:, 0].mean() > colours[:, 2].mean(), "a red cube"


def test_the_plan_round_trips_through_its_sidecar(video, tmp_path):
    graphs = build_plan(video)
    path = plan.write_plan(plan.plan_path(video.path), graphs)
    assert path.name == f"{video.path.stem}.plan.mcap" and plan.read_plan(path) == graphs


def test_a_video_without_segmentation_names_the_other_backend(video):
    from dataclasses import replace

    with pytest.raises(VideoError, match="OpenCV backend"):
        replace(video, segmentation=None).mask("cube_1", 0)


def test_reel_view_shows_the_plan_beside_its_video(video, tmp_path, capsys):
    from tests.test_view import Rrd

    graphs = build_plan(video)
    plan.write_plan(plan.plan_path(video.path), graphs)
    out = tmp_path / "video.rrd"
    assert reel(["view", str(video.path), "-o", str(out)]) == 0
    assert f"{len(graphs)} keyframes' object graphs" in " ".join(capsys.readouterr().out.split())
    rrd = Rrd(out)
    assert rrd.entities("/plan/objects") == {"/plan/objects/cube_1", "/plan/objects/plate_1"}
    texts = [t[0] if isinstance(t, list) else t for t in rrd.rows("/plan/keyframes", "TextLog:text")]
    assert len(texts) == len(graphs) and texts[-1].endswith("cube_1 - plate_1") and texts[0].endswith("no contact")
    assert rrd.rows("/plan/contacts", "LineStrips3D:strips"), "the contact drawn"


def test_the_plan_reads_as_one_step_carry_the_cube_onto_the_plate_and_a_scene_finds_its_keyframe(video):
    from roboreel.control.imitation.steps import Step, matching_keyframe, object_contacts, steps

    graphs = build_plan(video)
    grasp = next(g.keyframe for g in graphs if g.hand.closed)
    assert steps(graphs) == [Step(grasp, "cube_1", "plate_1", carried=True)], "approaching, retreating: no step"
    assert matching_keyframe(graphs, frozenset()) == 0, "a scene with nothing touching is where the plan starts"
    on_plate = frozenset({frozenset({"cube_1", "plate_1"})})
    assert matching_keyframe(graphs, on_plate) == grasp + 1 and object_contacts(graphs[-1]) == on_plate
    assert matching_keyframe(graphs, frozenset({frozenset({"plate_1", "bowl_1"})})) is None


def test_a_step_carries_the_target_from_where_it_is_onto_where_the_reference_is_now(video):
    from scipy.spatial.transform import Rotation

    from roboreel.control.imitation.step_motion import cloud_of, step_motion
    from roboreel.control.imitation.steps import steps

    graphs = build_plan(video)
    (step,) = steps(graphs)
    first, last = cloud_of(graphs[step.keyframe], "cube_1"), cloud_of(graphs[step.keyframe + 1], "cube_1")
    plate = cloud_of(graphs[step.keyframe + 1], "plate_1")

    def moved(points, degrees, shift):  # a new layout: each object elsewhere on the table, turned about its centre
        centre = points.mean(axis=0)
        return Rotation.from_euler("z", degrees, degrees=True).apply(points - centre) + centre + shift

    cube_now = moved(first, 30, [0.10, -0.05, 0.0])
    plate_now = moved(plate, -20, [-0.08, 0.12, 0.0])
    motion = step_motion(graphs, step, {"cube_1": cube_now, "plate_1": plate_now})
    start, end = (motion.poses[i][:3, :3] @ first.mean(0) + motion.poses[i][:3, 3] for i in (0, -1))
    np.testing.assert_allclose(start, cube_now.mean(0), atol=0.01)
    offset = last.mean(0) - plate.mean(0)  # where the cube ended on the plate in the video, from its centre
    goal = plate_now.mean(0) + Rotation.from_euler("z", -20, degrees=True).apply(offset)
    np.testing.assert_allclose(end, goal, atol=0.015)
    heights = [pose[:3, :3] @ first.mean(0) + pose[:3, 3] for pose in motion.poses]
    assert max(h[2] for h in heights) > start[2] + 0.03, "lifted on the way, as the video's hand lifted it"
    assert motion.start.fitness > 0.5 and motion.reference.fitness > 0.5


def test_imitating_the_hands_motion_repeats_the_videos_displacement_wherever_the_plate_is_now(video):
    from roboreel.control.imitation.step_motion import cloud_of, step_motion
    from roboreel.control.imitation.steps import steps

    graphs = build_plan(video)
    (step,) = steps(graphs)
    first, last = cloud_of(graphs[step.keyframe], "cube_1"), cloud_of(graphs[step.keyframe + 1], "cube_1")
    plate = cloud_of(graphs[step.keyframe + 1], "plate_1")
    cube_now, plate_now = first + np.array([0.10, -0.05, 0.0]), plate + np.array([-0.08, 0.12, 0.0])
    hand = step_motion(graphs, step, {"cube_1": cube_now, "plate_1": plate_now}, to_reference=False)
    end = hand.poses[-1][:3, :3] @ first.mean(0) + hand.poses[-1][:3, 3]
    np.testing.assert_allclose(end, cube_now.mean(0) + last.mean(0) - first.mean(0), atol=0.015)
    assert np.linalg.norm(end[:2] - plate_now[:, :2].mean(0)) > 0.1, "not onto the plate where it is now"
    assert hand.reference is None


def test_the_optical_flow_baselines_plan_has_a_sidecar_of_its_own_and_the_same_step(video, tmp_path):
    from roboreel.control.imitation.steps import steps
    from roboreel.learn.orion.plan import PlanSettings

    flowed = build_plan(video, PlanSettings(tracker="flow"))
    assert [(s.target, s.reference) for s in steps(flowed)] == [("cube_1", "plate_1")]
    assert plan.plan_path(video.path, "flow").name.endswith(".plan-flow.mcap")
    with pytest.raises(VideoError, match="unknown tracker 'sift'"):
        PlanSettings(tracker="sift")
