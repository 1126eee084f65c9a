"""``reel view``'s 3D scene adds up: read back from the written .rrd through rerun's dataframe API (a local
catalog server over the file), never recomputed with the view's own code."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
import rerun.chunk as rrc

from roboreel.cli.main import main as reel
from roboreel.control.debugger.recorded import load_run
from roboreel.control.env import EnvConfig, PandaEnv
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.index import episodes_in
from roboreel.schemas.codec import to_ns

CAMERAS = ("agentview", "eye_in_hand")
SIZE = 64
TIMELINE = "message_publish_time"  # the messages' own stamps


def _record(out: Path, task: str, steps: int, cameras: tuple[str, ...] = ()) -> Path:
    args = ["record", "--task", task, "--device", "scripted", "--episodes", "1", "--out", str(out)]
    args += ["--max-steps", str(steps), "--image-size", str(SIZE)]
    if cameras:
        args += ["--cameras", ",".join(cameras)]
    assert reel(args) == 0
    return next(iter(episodes_in(out)))


class Dataframes:
    """One .rrd file as a rerun dataset: each entity's rows, by component, on one timeline (or static)."""

    def __init__(self, rrd: Path) -> None:
        self.path = rrd
        self._server = rr.server.Server(host="127.0.0.1", datasets={"view": [str(rrd)]})
        self.dataset = self._server.client().get_dataset("view")
        self.columns = self.dataset.schema().component_columns()

    def close(self) -> None:
        self._server.shutdown()

    def entities(self, component: str) -> set[str]:
        return {c.entity_path for c in self.columns if c.component == component}

    def static(self, entity: str) -> set[str]:
        return {c.component for c in self.columns if c.entity_path == entity and c.is_static}

    def rows(self, entity: str, static: bool = False) -> pa.Table:
        return self.dataset.filter_contents([entity]).reader(index=None if static else TIMELINE).to_arrow_table()

    def static_transforms(self, kind: str) -> list[tuple[str, str]]:
        """(child, parent) of every static transform. A named static transform is one of several kept on its entity
        (rerun's URDF loader puts every joint on ``/tf_static``), of which the dataframe API returns the last only:
        these are read with rerun's chunk reader."""
        out = []
        for chunk in rrc.RrdReader(self.path).stream():
            batch = chunk.to_record_batch()
            if chunk.is_static and f"{kind}:child_frame" in batch.schema.names:
                children, parents = batch.column(f"{kind}:child_frame"), batch.column(f"{kind}:parent_frame")
                out += [(c[0], p[0]) for c, p in zip(children.to_pylist(), parents.to_pylist(), strict=True) if c and p]
        return out

    @staticmethod
    def column(table: pa.Table, entity: str, component: str) -> list:
        return table.column(f"{entity}:{component}").to_pylist()


@pytest.fixture(scope="module")
def two_cameras(tmp_path_factory) -> tuple[Path, Dataframes]:
    out = tmp_path_factory.mktemp("scene")
    episode = _record(out / "demos", "pick_place_cube", 40, CAMERAS)
    rrd = out / "ep.rrd"
    assert reel(["view", str(episode), "-o", str(rrd)]) == 0
    frames = Dataframes(rrd)
    yield episode, frames
    frames.close()


def _pose_matrix(translation, quaternion_xyzw) -> np.ndarray:
    x, y, z, w = quaternion_xyzw
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.array([w, x, y, z], dtype=float))
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rot.reshape(3, 3), translation
    return pose


def _by_time(table: pa.Table) -> np.ndarray:
    return table.column(TIMELINE).cast(pa.int64()).to_numpy()


def test_each_cameras_depth_lands_on_the_cube_through_the_logged_transforms_and_pinholes(two_cameras):
    episode, frames = two_cameras
    run = load_run(episode)
    env = PandaEnv(run.task, EnvConfig(cameras=CAMERAS, image_size=SIZE))
    cube = env.scene.part_ids["cube_1"]
    half = env.model.geom_size[next(g for g in range(env.model.ngeom) if env.scene.geom_part_ids[g] == cube)]
    with EpisodeReader(episode) as reader:
        recorded = {
            to_ns(m.message.timestamp): next(o.pose for o in m.message.objects if o.name == "cube_1")
            for m in reader.messages("panda/object_states")
        }
    checked, moving = 0, 0
    for camera in CAMERAS:
        depth_entity, pinhole_entity = f"/panda/cameras/{camera}/depth", f"/panda/cameras/{camera}/calibration"
        depth, pinhole = frames.rows(depth_entity), frames.rows(pinhole_entity)
        (tf_entity,) = [e for e in frames.entities("Transform3D:child_frame") if e.startswith("/panda/tf/")
                        and frames.column(frames.rows(e), e, "Transform3D:child_frame")[0] == [camera]]  # fmt: skip
        tf = frames.rows(tf_entity)
        (meter,) = frames.column(frames.rows(depth_entity, static=True), depth_entity, "DepthImage:meter")[0]
        tf_times, pin_times = _by_time(tf), _by_time(pinhole)
        poses = {}
        for i, stamp in enumerate(_by_time(depth)):
            step = next((s for s in run.steps if s.stamp == stamp), None)
            if step is None:
                continue
            # the chain the view logs: depth image plane -> pinhole -> camera frame -> world
            (plane,) = frames.column(depth, depth_entity, "CoordinateFrame:frame")[i]
            p = int(np.searchsorted(pin_times, stamp, side="right")) - 1
            assert frames.column(pinhole, pinhole_entity, "Pinhole:child_frame")[p] == [plane]
            assert frames.column(pinhole, pinhole_entity, "Pinhole:parent_frame")[p] == [camera]
            k = np.array(frames.column(pinhole, pinhole_entity, "Pinhole:image_from_camera")[p][0]).reshape(3, 3).T
            t = int(np.searchsorted(tf_times, stamp, side="right")) - 1
            assert frames.column(tf, tf_entity, "Transform3D:parent_frame")[t] == ["world"]
            pose = _pose_matrix(
                frames.column(tf, tf_entity, "Transform3D:translation")[t][0],
                frames.column(tf, tf_entity, "Transform3D:quaternion")[t][0],
            )
            poses[stamp] = pose
            (fmt,) = frames.column(depth, depth_entity, "DepthImage:format")[i]
            buffer = np.array(frames.column(depth, depth_entity, "DepthImage:buffer")[i][0], dtype=np.uint8)
            metres = buffer.view("<u2").reshape(fmt["height"], fmt["width"]) / meter
            env.set_state(step.state)
            v, u = np.nonzero(env.render(camera).segmentation == cube)
            if len(u) < 3 or i % 5:  # every fifth frame where the camera sees the cube
                continue
            z = metres[v, u]
            rays = np.linalg.solve(k, np.stack([u + 0.5, v + 0.5, np.ones_like(z)]))
            world = (pose[:3, :3] @ (rays * z) + pose[:3, 3:4]).T
            # distance from each point to the cube's box at its recorded pose
            c = recorded[stamp]
            box = _pose_matrix(
                [c.position.x, c.position.y, c.position.z + half[2]],
                [c.orientation.x, c.orientation.y, c.orientation.z, c.orientation.w],
            )
            local = (world - box[:3, 3]) @ box[:3, :3]
            outside = np.linalg.norm(np.maximum(np.abs(local) - half, 0.0), axis=1)
            assert outside.max() < 0.01, f"{camera} at {stamp}: a cube pixel lands {outside.max():.3f} m off the cube"
            checked += 1
            earlier = [s for s in poses if s < stamp]
            if earlier and np.linalg.norm(poses[max(earlier)][:3, 3] - pose[:3, 3]) > 1e-3:
                moving += 1
    assert checked >= 4 and moving >= 1, (checked, moving)


def test_every_3d_entity_has_a_path_to_the_world_at_every_time_it_is_shown(two_cameras):
    _, frames = two_cameras
    edges: dict[str, list[tuple[int, str]]] = {}  # child frame -> (from time, parent frame); static from -1
    for kind in ("Transform3D", "Pinhole"):
        for child, parent in frames.static_transforms(kind):
            edges.setdefault(child, []).append((-1, parent))
        for entity in frames.entities(f"{kind}:child_frame"):
            if f"{kind}:child_frame" in frames.static(entity):
                continue
            table = frames.rows(entity)
            times = list(_by_time(table))
            parents = frames.column(table, entity, f"{kind}:parent_frame")
            for when, child, parent in zip(
                times, frames.column(table, entity, f"{kind}:child_frame"), parents, strict=True
            ):
                if child and parent:
                    edges.setdefault(child[0], []).append((when, parent[0]))
    assert edges["world"] == [(-1, "tf#/")], "the world hangs under rerun's root"

    def reaches_world(frame: str, when: int) -> bool:
        for _ in range(64):
            if frame == "world":
                return True
            known = [(t, parent) for t, parent in edges.get(frame, []) if t <= when]
            if not known:
                return False
            frame = max(known)[1]
        return False

    shown = frames.entities("CoordinateFrame:frame")
    assert {"/world/cube_1/box", "/panda/cameras/eye_in_hand/depth"} <= shown
    start = min(t for links in edges.values() for t, _ in links if t >= 0)
    for entity in shown:
        static = "CoordinateFrame:frame" in frames.static(entity)
        table = frames.rows(entity, static=static)
        times = [start] * table.num_rows if static else list(_by_time(table))
        for when, frame in zip(times, frames.column(table, entity, "CoordinateFrame:frame"), strict=True):
            assert frame and reaches_world(frame[0], when), f"{entity} in {frame} has no path to the world at {when}"


@pytest.fixture(scope="module")
def kitchen(tmp_path_factory) -> tuple[Path, Dataframes]:
    out = tmp_path_factory.mktemp("kitchen")
    episode = _record(out / "demos", "kitchen", 12)
    rrd = out / "ep.rrd"
    assert reel(["view", str(episode), "-o", str(rrd)]) == 0
    frames = Dataframes(rrd)
    yield episode, frames
    frames.close()


@pytest.mark.parametrize("which", ["two_cameras", "kitchen"])
def test_the_world_is_drawn_from_the_model_and_posed_by_the_recorded_states(which, request):
    episode, frames = request.getfixturevalue(which)
    with EpisodeReader(episode) as reader:
        model = mujoco.MjModel.from_xml_string(reader.attachments()["model.xml"][1].decode())
        states = [m.message for m in reader.messages("panda/object_states")]
    names = [o.name for o in states[0].objects]
    assert "main_table" in names and (which != "kitchen" or {"flat_stove_1", "pot_1"} <= set(names))
    drawn = {e.split("/")[2] for e in frames.entities("CoordinateFrame:frame") if e.startswith("/world/")}
    assert set(names) <= drawn, "every part is drawn"
    for name in names:
        body = model.body(name).id
        # the part's own frame holds what no joint of its own moves (a knob or a drawer has a frame of its own)
        below = {b for b in range(model.nbody) if b == body or (_ancestor(model, b, body) and _rigid(model, b, body))}
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in below]
        boxes = [model.geom_size[g] for g in geoms if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
        cylinders = [model.geom_size[g][:2] for g in geoms if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER]
        for kind, expected, component in (("box", boxes, "Boxes3D:half_sizes"), ("cylinder", cylinders, None)):
            entity = f"/world/{name}/{kind}"
            if not expected:
                continue
            static = frames.rows(entity, static=True)
            assert frames.column(static, entity, "CoordinateFrame:frame")[0] == [f"object/{name}"]
            if component:
                logged = np.array(frames.column(static, entity, component)[0])
            else:
                lengths = frames.column(static, entity, "Cylinders3D:lengths")[0]
                radii = frames.column(static, entity, "Cylinders3D:radii")[0]
                logged = np.column_stack([radii, np.array(lengths) / 2])
            np.testing.assert_allclose(np.sort(logged, axis=0), np.sort(np.array(expected), axis=0), atol=1e-6)
        # once, static: no geometry on any timeline
        assert not [c for c in frames.columns if c.entity_path.startswith(f"/world/{name}/") and not c.is_static]
        # the part's frame follows its recorded states, one transform per state message
        entity = f"/panda/object_states/tf/{rr.escape_entity_path_part(name)}"
        tf = frames.rows(entity)
        recorded = [next(o.pose.position for o in s.objects if o.name == name) for s in states]
        np.testing.assert_allclose(
            np.array([t[0] for t in frames.column(tf, entity, "Transform3D:translation")]),
            np.array([[p.x, p.y, p.z] for p in recorded]),
            atol=1e-6,
        )


def _rigid(model: mujoco.MjModel, body: int, root: int) -> bool:
    """Whether no joint moves ``body`` relative to ``root``, its ancestor."""
    while body != root:
        if model.body_jntnum[body]:
            return False
        body = int(model.body_parentid[body])
    return True


def _ancestor(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body != 0:
        body = int(model.body_parentid[body])
        if body == root:
            return True
    return False


def test_a_drawer_is_drawn_where_the_simulators_joint_put_it(tmp_path):
    """``object_states`` poses the cabinet as a whole: the drawer the expert pulls out moves by the joint's travel."""
    episode = _record(tmp_path / "demos", "open_drawer", 120)
    rrd = tmp_path / "ep.rrd"
    assert reel(["view", str(episode), "-o", str(rrd)]) == 0
    with EpisodeReader(episode) as reader:
        model = mujoco.MjModel.from_xml_string(reader.attachments()["model.xml"][1].decode())
        qpos = [np.frombuffer(m.message.qpos.data, m.message.qpos.dtype) for m in reader.messages("panda/sim_state")]
    cabinet = model.body("wooden_cabinet_1").id
    slides = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE
              and _ancestor(model, int(model.jnt_bodyid[j]), cabinet)]  # fmt: skip
    travel = {j: qpos[-1][model.jnt_qposadr[j]] - qpos[0][model.jnt_qposadr[j]] for j in slides}
    moved = max(travel, key=lambda j: abs(travel[j]))
    assert abs(travel[moved]) > 0.02, "the expert opened a drawer"
    drawer = model.body(int(model.jnt_bodyid[moved])).name
    frames = Dataframes(rrd)
    try:
        part = rr.escape_entity_path_part(f"wooden_cabinet_1/{drawer}")
        entity = f"/panda/sim_state/tf/{part}"
        tf = frames.rows(entity)
        assert tf.num_rows == len(qpos), "one transform per state"
        assert frames.column(tf, entity, "Transform3D:parent_frame")[0] == ["object/wooden_cabinet_1"]
        xyz = np.array([t[0] for t in frames.column(tf, entity, "Transform3D:translation")])
        np.testing.assert_allclose(np.linalg.norm(xyz[-1] - xyz[0]), abs(travel[moved]), atol=1e-5)
        # its geometry is drawn once, in the drawer's own frame
        drawn = [e for e in frames.entities("CoordinateFrame:frame") if e.startswith(f"/world/{part}/")]
        assert drawn and all(frames.static(e) for e in drawn)
    finally:
        frames.close()
