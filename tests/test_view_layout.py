"""``reel view``'s default layout for a two-camera demonstration, checked on the blueprint objects it sends."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb

from roboreel.cli.main import main as reel
from roboreel.recorder.episode_writer import EpisodeWriter
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.index import episodes_in
from roboreel.replay.view.blueprint import default_blueprint
from roboreel.replay.view.viewer import log_episodes
from roboreel.schemas import builders, skills
from roboreel.schemas.command import Command
from roboreel.schemas.episode_meta import EpisodeMetadata
from roboreel.schemas.messages import MESSAGE_TYPES
from tests.conftest import T0
from tests.test_view import Rrd

PolicyOutput = MESSAGE_TYPES["roboreel.PolicyOutput"]


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> Path:
    """A two-camera demonstration with two skills sidecars beside it: the expert's phases and one more."""
    out = tmp_path_factory.mktemp("layout") / "demos"
    args = ["--task", "pick_place_cube", "--device", "scripted", "--episodes", "1", "--out", str(out)]
    assert reel(["record", *args, "--speed", "8", "--cameras", "agentview,eye_in_hand", "--image-size", "32"]) == 0
    episode = next(iter(episodes_in(out)))
    with EpisodeReader(episode) as r:
        start, end = r.time_span
    halves = [skills.Segment(start, (start + end) // 2, 0, "reach"), skills.Segment((start + end) // 2, end, 1, "put")]
    skills.write_segments(skills.sidecar_path(episode, "found"), "demo", halves)
    return episode


@pytest.fixture(scope="module")
def viewed(demo, tmp_path_factory) -> tuple[rrb.Blueprint, Rrd]:
    """The default blueprint of the demonstration, and the recording it lays out."""
    rrd = tmp_path_factory.mktemp("layout-rrd") / "demo.rrd"
    rec = rr.RecordingStream("roboreel")
    rec.save(rrd)
    blueprint = default_blueprint(log_episodes(rec, [demo]))
    rec.flush()
    rec.disconnect()
    return blueprint, Rrd(rrd)


def _views(part) -> list:
    """Every view of a blueprint part, depth first, in layout order."""
    if isinstance(part, rrb.Container):
        return [v for child in part.contents for v in _views(child)]
    return [part]


def _shows(view, entity: str) -> bool:
    """Whether a view's contents take ``entity`` (rerun's rule: the last matching query wins)."""
    taken = False
    for query in view.contents:
        sign, pattern = query.split(" ", 1)
        prefix = pattern.removesuffix("/**")
        if entity == pattern or (pattern.endswith("/**") and (entity == prefix or entity.startswith(prefix + "/"))):
            taken = sign == "+"
    return taken


def test_the_panels_lead_with_the_cameras_then_the_scene_then_what_the_robot_did(viewed):
    blueprint, _ = viewed
    views = _views(blueprint.root_container)
    kinds = [v.class_identifier for v in views]
    assert kinds[:4] == ["2D"] * 4 and kinds[4] == "3D", "cameras first, then the 3D scene"
    plots = [v.name for v in views if v.class_identifier in ("TimeSeries", "StateTimeline")]
    assert plots == ["joints", "actions", "gripper", "predicates", "skills", "operator", "command"]
    assert kinds.index("TimeSeries") > kinds.index("3D")


def test_each_camera_shows_rgb_beside_depth(viewed):
    blueprint, rrd = viewed
    cameras = blueprint.root_container.contents[0]
    rows = {row.name: row for row in cameras.contents}
    assert set(rows) == {"agentview", "eye_in_hand"}
    for name, row in rows.items():
        assert isinstance(row, rrb.Horizontal)
        origins = [str(v.origin) for v in row.contents]
        assert origins == [f"/panda/cameras/{name}/rgb/compressed", f"/panda/cameras/{name}/depth"]
        assert rrd.rows(origins[0], "EncodedImage:blob") and rrd.rows(origins[1], "DepthImage:buffer")


def test_text_records_go_to_a_text_panel_never_a_plot(viewed):
    blueprint, rrd = viewed
    views = _views(blueprint.root_container)
    texts = {e for (e, c) in rrd.columns if c in ("TextLog:text", "TextDocument:text")}
    assert "/plots/episode/outcome/outcome" in texts and "/panda/log" in texts
    plots = [v for v in views if v.class_identifier == "TimeSeries"]
    assert not [(v.name, e) for v in plots for e in texts if _shows(v, e)], "a text record in a time-series view"
    (log,) = [v for v in views if v.class_identifier == "TextLog"]
    assert _shows(log, "/plots/episode/outcome/outcome") and _shows(log, "/panda/log")
    assert rrd.rows("/plots/episode/outcome/outcome", "TextLog:text") == [["outcome: success"]]
    scalars = {e for (e, c) in rrd.columns if c == "Scalars:scalars" and e.startswith("/plots/episode/")}
    assert not scalars, "no drops: no drop plot"


def test_the_predicates_are_plotted_as_steps(viewed):
    blueprint, rrd = viewed
    (predicates,) = [v for v in _views(blueprint.root_container) if v.name == "predicates"]
    series = {e for (e, c) in rrd.columns if c == "Scalars:scalars" and e.startswith("/plots/panda/task_status/")}
    assert "/plots/panda/task_status/success" in series and len(series) >= 2
    assert all(_shows(predicates, e) for e in series)
    (lines,) = predicates.defaults
    mode = lines.interpolation_mode.as_arrow_array().to_pylist()
    assert mode == [rr.components.InterpolationMode.StepAfter.value]


def test_each_skills_sidecar_gets_a_timeline_track(viewed):
    """The expert's phases, written by the recording, and another sidecar's segments: two tracks in one panel."""
    blueprint, rrd = viewed
    (track,) = [v for v in _views(blueprint.root_container) if v.class_identifier == "StateTimeline"]
    found, expert = "/plots/annotations/skills/skills-found/skill", "/plots/annotations/skills/skills-expert/skill"
    assert _shows(track, found) and _shows(track, expert)
    assert sorted(s[0] for s in rrd.rows(found, "StateChange:state")) == ["", "", "put", "reach"]
    assert sorted(s[0] for s in rrd.rows(expert, "StateChange:state")) == ["", "On(cube_1, plate_1)"]


def test_the_3d_eye_looks_at_the_workspace(demo, viewed):
    blueprint, _ = viewed
    (scene,) = [v for v in _views(blueprint.root_container) if v.class_identifier == "3D"]
    eye = scene.properties["EyeControls3D"]
    (target,) = np.array(eye.look_target.as_arrow_array().to_pylist())
    (position,) = np.array(eye.position.as_arrow_array().to_pylist())
    with EpisodeReader(demo) as r:
        objects = np.array([
            (o.pose.position.x, o.pose.position.y, o.pose.position.z)
            for m in r.messages("panda/object_states")
            for o in m.message.objects
        ])  # fmt: skip
        transforms = next(iter(r.messages("panda/tf"))).message.transforms
        (base,) = [t for t in transforms if t.child_frame_id == "panda_link0"]
    assert np.all(target >= objects.min(axis=0)) and np.all(target <= objects.max(axis=0)), "it looks at the objects"
    workspace = np.vstack([objects, [[base.translation.x, base.translation.y, base.translation.z]]])
    reach = np.linalg.norm(workspace - target, axis=1).max()
    assert np.linalg.norm(position - target) > 2 * reach, "far enough back to see the robot and every object"
    assert position[2] > target[2], "it looks down on the table"
    assert position[0] > target[0] > base.translation.x, "from the side facing the robot, not from behind it"


def test_drops_are_warning_lines_beside_the_outcome(tmp_path):
    """The recorder's drop and gap counts are text at the episode's end: a count at one instant is no plot."""
    writer = EpisodeWriter(tmp_path, EpisodeMetadata(episode_id="dropped", task_id="known"))
    writer.write("panda/task_status", builders.task_status("known", {"Up(cube)": False}, T0), log_time=T0)
    camera = "panda/cameras/agentview/rgb/compressed"
    episode = writer.close("failure", reason="the cube fell", dropped={camera: 3}, gaps={"panda/joint_states": 2})
    assert reel(["view", str(episode), "-o", str(tmp_path / "dropped.rrd")]) == 0
    rrd = Rrd(tmp_path / "dropped.rrd")
    entity = "/plots/episode/outcome/outcome"
    lines = [row[0] for row in rrd.rows(entity, "TextLog:text")]
    assert lines == ["outcome: failure (the cube fell)", f"dropped 3 on {camera}", "gaps 2 on panda/joint_states"]
    assert [row[0] for row in rrd.rows(entity, "TextLog:level")] == ["INFO", "WARN", "WARN"]
    assert not [e for (e, c) in rrd.columns if c == "Scalars:scalars" and e.startswith("/plots/episode/")]


def _policy_rollout(tmp_path, skills: list[int]):
    """A rollout's policy outputs, each naming the skill that acted (-1: a flat policy), viewed: (blueprint, rrd)."""
    writer = EpisodeWriter(tmp_path, EpisodeMetadata(episode_id="rollout", task_id="known", source="policy"))
    for k, skill in enumerate(skills):
        stamp = T0 + k * 50_000_000
        action = Command("ee_delta", np.zeros(6), 0.0).to_action(stamp=stamp, obs_stamp=stamp, source="test")
        output = PolicyOutput(skill_index=skill)
        output.action.CopyFrom(action)
        writer.write("panda/policy_output", builders.stamped(output, stamp), log_time=stamp)
    episode = writer.close("success")
    rec = rr.RecordingStream("roboreel")
    rec.save(tmp_path / "rollout.rrd")
    blueprint = default_blueprint(log_episodes(rec, [episode]))
    rec.flush()
    rec.disconnect()
    return blueprint, Rrd(tmp_path / "rollout.rrd")


def test_a_hierarchical_policys_skills_get_a_timeline_track(tmp_path):
    """The track changes state where the skill index changes."""
    blueprint, rrd = _policy_rollout(tmp_path, [0, 0, 1, 1, 1, 0])
    assert [s[0] for s in rrd.rows("/plots/panda/policy_output/skill", "StateChange:state")] == [
        "skill 0", "skill 1", "skill 0"
    ]  # fmt: skip
    (track,) = [v for v in _views(blueprint.root_container) if v.class_identifier == "StateTimeline"]
    assert _shows(track, "/plots/panda/policy_output/skill")
    (actions,) = [v for v in _views(blueprint.root_container) if v.name == "actions"]
    assert _shows(actions, "/plots/panda/policy_output/ee_delta/dx")
    assert not _shows(actions, "/plots/panda/policy_output/skill")


def test_a_flat_policy_gets_no_empty_skills_panel(tmp_path):
    """A BC-RNN rollout names no skill (-1): a skills panel would only say "No state data"."""
    blueprint, _ = _policy_rollout(tmp_path, [-1, -1, -1])
    assert not [v for v in _views(blueprint.root_container) if v.class_identifier == "StateTimeline"]
