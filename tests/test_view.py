"""``reel view``: a recorded episode in rerun, checked by reading the .rrd back (rerun's own chunk reader)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import rerun.chunk as rrc
from mcap_protobuf.writer import Writer as ProtobufWriter

from roboreel.cli.main import main as reel
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.index import episodes_in
from roboreel.schemas import codec
from roboreel.schemas.messages import MESSAGE_TYPES, CompressedImage, PoseInFrame
from tests.conftest import T0

RERUN = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
SkillSegment = MESSAGE_TYPES["roboreel.SkillSegment"]


@pytest.fixture(scope="module")
def episode(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("view") / "demos"
    args = ["--task", "pick_place_cube", "--device", "scripted", "--episodes", "1", "--out", str(out)]
    assert reel(["record", *args, "--speed", "8", "--cameras", "agentview", "--image-size", "32"]) == 0
    return next(iter(episodes_in(out)))


class Rrd:
    """An .rrd file's recording chunks, by entity and component: rows, values, timelines."""

    def __init__(self, path: Path) -> None:
        verify = subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120)
        assert verify.returncode == 0, verify.stderr
        self.columns: dict[tuple[str, str], list] = defaultdict(list)
        self.timelines: dict[str, set[str]] = defaultdict(set)
        reader = rrc.RrdReader(path)
        self.blueprints = reader.blueprints() if callable(reader.blueprints) else reader.blueprints
        for chunk in reader.stream():
            batch = chunk.to_record_batch()
            self.timelines[chunk.entity_path] |= set(chunk.timeline_names)
            for name in batch.schema.names:
                if ":" in name:
                    values = batch.column(name)
                    self.columns[(chunk.entity_path, name.split("@")[-1])].extend(values.to_pylist())

    def rows(self, entity: str, component: str) -> list:
        return self.columns.get((entity, component), [])

    def entities(self, prefix: str) -> set[str]:
        return {entity for entity, _ in self.columns if entity.startswith(prefix)}


def _view(*paths: Path, out: Path, capsys=None) -> Rrd:
    assert reel(["view", *map(str, paths), "-o", str(out)]) == 0
    return Rrd(out)


def test_view_of_a_recorded_episode_has_images_robot_links_tcp_path_and_actions(episode, tmp_path, capsys):
    with EpisodeReader(episode) as r:
        counts = {t.topic: t.count for t in r.topics()}
        joints = [m.message for m in r.messages("panda/joint_states")]
        actions = [m.message for m in r.messages("panda/action")]
        tcp = [m.message for m in r.messages("panda/ee_pose")]
    rrd = _view(episode, out=tmp_path / "ep.rrd")
    printed = capsys.readouterr().out
    assert "wrote" in printed and "panda/joint_states" in printed

    # camera images, imported by rerun (never decoded by us), and metric depth in the camera's image plane
    camera = "/panda/cameras/agentview"
    assert (
        len(rrd.rows(f"{camera}/rgb/compressed", "EncodedImage:blob"))
        == counts["panda/cameras/agentview/rgb/compressed"]
    )
    assert len(rrd.rows(f"{camera}/depth", "DepthImage:buffer")) == counts["panda/cameras/agentview/depth"]
    assert not rrd.rows(f"{camera}/depth", "Image:buffer"), "depth is relabelled, not imported twice"
    assert rrd.rows(f"{camera}/depth", "DepthImage:meter") == [[1000.0]]
    frames = rrd.rows(f"{camera}/depth", "CoordinateFrame:frame")
    assert frames and all(f == ["agentview_image_plane"] for f in frames)

    # one transform per recorded joint state for every arm joint, with the recorded angle
    for i in range(1, 8):
        entity = f"/panda/joint_states/tf/panda_joint{i}"
        child = rrd.rows(entity, "Transform3D:child_frame")
        assert len(child) == len(joints) and child[0] == [f"panda_link{i}"]
    quats = np.array([q[0] for q in rrd.rows("/panda/joint_states/tf/panda_joint1", "Transform3D:quaternion")])
    angles = 2 * np.arctan2(quats[:, 2], quats[:, 3])  # joint 1 turns about z
    recorded = np.array([j.joints[0].position for j in joints])
    np.testing.assert_allclose(np.unwrap(angles), recorded, atol=1e-5)
    assert rrd.entities("/robot/panda/"), "the robot's meshes come from its URDF"
    assert rrd.rows("/panda/tf/agentview", "Transform3D:child_frame"), "the robot base and camera poses from panda/tf"

    # the TCP path: a line through every recorded pose, and the current point on the timelines
    (path,) = rrd.rows("/panda/ee_pose/tcp/path", "LineStrips3D:strips")
    assert len(path[0]) == len(tcp)
    np.testing.assert_allclose(path[0][-1], [tcp[-1].pose.position.x, tcp[-1].pose.position.y, tcp[-1].pose.position.z])
    assert len(rrd.rows("/panda/ee_pose/tcp/now", "Points3D:positions")) == len(tcp)

    # the action series, one per dimension, with the recorded values on the importer's timelines
    dx = [v[0] for v in rrd.rows("/plots/panda/action/ee_delta/dx", "Scalars:scalars")]
    np.testing.assert_allclose(dx, [a.values[0] for a in actions])
    assert len(rrd.rows("/plots/panda/action/gripper", "Scalars:scalars")) == len(actions)
    assert {"message_log_time", "message_publish_time"} <= rrd.timelines["/plots/panda/action/ee_delta/dx"]
    assert rrd.timelines["/plots/panda/action/ee_delta/dx"] == rrd.timelines[f"{camera}/rgb/compressed"]
    # task predicates, and the outcome with the recorder's drop counts
    assert rrd.entities("/plots/panda/task_status/")
    assert rrd.rows("/plots/episode/outcome/outcome", "TextLog:text") == [["outcome: success"]]
    assert rrd.blueprints, "the default layout is in the file"


def test_sidecar_annotations_are_shown_on_the_same_timelines(episode, tmp_path):
    copy = tmp_path / episode.name
    shutil.copy(episode, copy)
    with EpisodeReader(copy) as r:
        start, end = r.time_span
    mid = (start + end) // 2
    sidecar = copy.with_name(copy.name.removesuffix(".mcap") + ".skills.mcap")
    with open(sidecar, "wb") as f:
        writer = ProtobufWriter(f)
        for index, (a, b, label) in enumerate([(start, mid, "reach"), (mid, end, "place")]):
            segment = SkillSegment(skill_index=index, label=label)
            codec.set_ns(segment.start, a)
            codec.set_ns(segment.end, b)
            writer.write_message("annotations/skills", segment, log_time=a, publish_time=a)
        writer.finish()
    rrd = _view(copy, out=tmp_path / "ann.rrd")
    steps = [v[0] for v in rrd.rows("/plots/annotations/skills/skills/skill_index", "Scalars:scalars")]
    assert sorted(steps) == [-1.0, -1.0, 0.0, 1.0]
    assert rrd.rows("/plots/annotations/skills/skills/labels", "TextLog:text") == [["reach"], ["place"]]


def test_a_foreign_mcap_shows_what_it_can_and_says_what_it_skipped(tmp_path, capsys):
    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as f:
        writer = ProtobufWriter(f)
        for i in range(5):
            pose = PoseInFrame(frame_id="map")
            pose.pose.position.x = float(i)
            pose.pose.orientation.w = 1.0
            writer.write_message("robot/pose", pose, log_time=T0 + i, publish_time=T0 + i)
            image = CompressedImage(frame_id="cam", format="jpeg", data=b"\xff\xd8 not really a jpeg")
            writer.write_message("robot/camera", image, log_time=T0 + i, publish_time=T0 + i)
        raw = writer._writer
        channel = raw.register_channel("/odom", "json", raw.register_schema("Odometry", "jsonschema", b"{}"))
        raw.add_message(channel, T0, b'{"x": 1}', T0)
        writer.finish()
    rrd = _view(path, out=tmp_path / "foreign.rrd")
    printed = capsys.readouterr().out
    assert "no roboreel metadata" in printed
    assert "1 skipped" in printed and "/odom" in printed
    assert len(rrd.rows("/robot/camera", "EncodedImage:blob")) == 5
    (line,) = rrd.rows("/robot/pose/tcp/path", "LineStrips3D:strips")
    assert [p[0] for p in line[0]] == [0.0, 1.0, 2.0, 3.0, 4.0]


def test_several_episodes_get_a_subtree_each(episode, tmp_path):
    other = tmp_path / "other.mcap"
    shutil.copy(episode, other)
    rrd = _view(episode, other, out=tmp_path / "two.rrd")
    for name in (episode.name.removesuffix(".mcap"), "other"):
        assert rrd.rows(f"/{name}/panda/joint_states/tf/panda_joint1", "Transform3D:child_frame")
        assert rrd.rows(f"/{name}/plots/panda/action/gripper", "Scalars:scalars")
    assert rrd.entities("/robot/panda/") and not rrd.entities("/other/robot"), "one robot model, posed by both"


def test_view_of_a_missing_file_is_a_clear_error(tmp_path, capsys):
    assert reel(["view", str(tmp_path / "nope.mcap"), "-o", str(tmp_path / "x.rrd")]) == 2
    assert "nope.mcap" in capsys.readouterr().err


@pytest.mark.parametrize("joint", ["panda_joint1", "panda_joint4", "panda_joint7", "panda_finger_joint1"])
def test_joint_transforms_equal_rerun_urdf_loader(joint):
    """Our vectorised joint transforms give what rerun's own ``compute_transform`` gives, value by value."""
    from roboreel.replay.view.kinematics import joint_transforms
    from roboreel.replay.view.scene import RobotModel

    urdf_joint = RobotModel.for_robot("panda", "robot").tree.get_joint_by_name(joint)
    values = np.random.default_rng(0).uniform(urdf_joint.limit_lower, urdf_joint.limit_upper, 8)
    translations, quaternions = joint_transforms(urdf_joint, values)
    for value, t, q in zip(values, translations, quaternions, strict=True):
        theirs = urdf_joint.compute_transform(value, clamp=False)
        np.testing.assert_allclose(t, theirs.translation.as_arrow_array().to_pylist()[0], atol=1e-6)
        expected = np.array(theirs.quaternion.as_arrow_array().to_pylist()[0])
        np.testing.assert_allclose(q * np.sign(q @ expected), expected, atol=1e-6)  # q and -q are one rotation
