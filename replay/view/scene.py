"""The 3D scene rerun's importer cannot build alone: the robot, its TCP path and the objects.

Everything is placed through rerun's named transform frames, the ones the importer already
uses for our Foxglove topics: ``<robot>/tf`` (FrameTransforms) puts the robot base and the
cameras in ``world``; a camera's calibration becomes a pinhole from ``<camera>`` to
``<camera>_image_plane``, where its images live. We add the frames it cannot know: each
URDF joint (rerun's URDF loader draws the links' meshes, posed here by the recorded joint
values) and each object, a frame ``object/<name>`` posed by each recorded state and, from the
start, statically by its first one, so it is in the world at every time it is drawn (before
the first state rerun had no path to it: the 3D view's error badge). The objects and fixtures
are drawn in those frames as their geoms, once, when the episode carries its MuJoCo model
(``geometry.py``). (Depth, a ``DepthImage`` in the image plane that rerun back-projects into a
point cloud, is relabelled on its way through the importer, and the robot's ``tf`` is split
into one entity per frame there: ``importer.py``.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr

from ..robots import DESCRIPTIONS, use_ros_package_path
from .geometry import WorldModel, log_world
from .kinematics import joint_transforms
from .streams import Stream, groups, numbers

WORLD_FRAME = "world"


def repeated(name: str, n: int) -> np.ndarray:
    """One frame name for each of ``n`` rows, as rerun takes it without a Python string per row."""
    return pa.array([name] * n, pa.utf8())


def link_world(rec: rr.RecordingStream) -> None:
    """Hang the named ``world`` frame under rerun's implicit root, so entities without a frame show beside it."""
    rec.log("/tf/world", rr.Transform3D(parent_frame="tf#/", child_frame=WORLD_FRAME), static=True)


class RobotModel:
    """A robot's URDF, drawn once by rerun's URDF loader, and its joints posed from recorded joint states."""

    def __init__(self, urdf: Path, entity: str) -> None:
        use_ros_package_path()  # the URDF's package:// meshes
        self.tree = rr.urdf.UrdfTree.from_file_path(str(urdf), entity_path_prefix=entity)

    @classmethod
    def for_robot(cls, robot: str, entity: str) -> RobotModel | None:
        describe = DESCRIPTIONS.get(robot)
        return cls(describe().urdf, entity) if describe else None

    def log_model(self, rec: rr.RecordingStream) -> None:
        self.tree.log_urdf_to_recording(rec)

    def pose_joints(self, rec: rr.RecordingStream, tf_entity: str, stream: Stream) -> list[str]:
        """One transform per message for every joint the messages name; returns the joints posed."""
        values = stream.joint_positions()
        posed = []
        for name, series in values.items():
            joint = self.tree.get_joint_by_name(name)
            moved = joint_transforms(joint, series) if joint is not None and not np.isnan(series).any() else None
            if moved is None:
                continue
            translations, quaternions = moved
            columns = rr.Transform3D.columns(
                translation=translations,
                quaternion=quaternions,
                parent_frame=repeated(joint.parent_link, len(series)),
                child_frame=repeated(joint.child_link, len(series)),
            )
            rec.send_columns(f"{tf_entity}/{name}", indexes=stream.times(), columns=columns)
            posed.append(name)
        return posed


def tcp_path(rec: rr.RecordingStream, entity: str, stream: Stream) -> str:
    """The whole path as one line (static) and the current TCP as a point, in the pose's own frame.

    The poses are the importer's (a PoseInFrame becomes ``InstancePoses3D`` in a named frame)."""
    translations = stream.component("InstancePoses3D:translations")  # fixed-size lists of 3, null without a pose
    posed = translations.is_valid()
    rows = np.flatnonzero(posed.to_numpy(zero_copy_only=False))
    positions = translations.filter(posed).flatten().to_numpy().reshape(-1, 3).astype(np.float32)
    frame = WORLD_FRAME
    if "CoordinateFrame:frame" in stream.columns.column_names:
        frame = stream.component("CoordinateFrame:frame")[0].as_py() or WORLD_FRAME
    rec.log(f"{entity}/path", rr.LineStrips3D([positions], radii=0.002), rr.CoordinateFrame(frame), static=True)
    rec.log(f"{entity}/now", rr.CoordinateFrame(frame), static=True)
    rec.send_columns(f"{entity}/now", indexes=stream.times(rows), columns=rr.Points3D.columns(positions=positions))
    return f"path of {len(positions)} poses in {frame}"


def object_poses(
    rec: rr.RecordingStream, entity: str, stream: Stream, world: WorldModel | None = None, world_entity: str = "/world"
) -> str:
    """Each object's pose as a frame of its own, drawn as axes with its name, and as its geoms from ``world``."""
    message = stream.message
    objects = message.field("objects")
    rows = pc.list_parent_indices(objects).to_numpy()
    flat = pc.list_flatten(objects)
    pose = flat.field("pose")
    position, orientation = pose.field("position"), pose.field("orientation")
    xyz = np.stack([numbers(position.field(a)) for a in "xyz"], axis=1)
    xyzw = np.stack([numbers(orientation.field(a)) for a in "xyzw"], axis=1)
    parent = message.field("frame_id")[0].as_py() or WORLD_FRAME
    tracks = groups(flat.field("name"))
    for name, where in tracks.items():
        frame, part = f"object/{name}", rr.escape_entity_path_part(name)
        rec.log(
            f"{entity}/{part}",
            rr.Points3D([[0.0, 0.0, 0.0]], labels=[name], radii=0.005),
            rr.TransformAxes3D(0.05),
            rr.CoordinateFrame(frame),
            static=True,
        )
        first = where[0]
        rec.log(  # the frame's place before its first state (rerun keeps a static and a temporal transform apart)
            f"{entity}/tf_start/{part}",
            rr.Transform3D(translation=xyz[first], quaternion=xyzw[first], parent_frame=parent, child_frame=frame),
            static=True,
        )
        rec.send_columns(
            f"{entity}/tf/{part}",
            indexes=stream.times(rows[where]),
            columns=rr.Transform3D.columns(
                translation=xyz[where],
                quaternion=xyzw[where],
                parent_frame=repeated(parent, len(where)),
                child_frame=repeated(frame, len(where)),
            ),
        )
    shown = f"poses of {len(tracks)} objects"
    if world is not None:
        shown += f"; drawn from the model: {log_world(rec, world_entity, world, tracks, parent)}"
    return shown


def fixture_joints(rec: rr.RecordingStream, entity: str, stream: Stream, world: WorldModel, parts: list[str]) -> str:
    """The parts' moving bodies (drawers, doors, knobs) posed by the simulator's joints, one transform per state:
    ``object_states`` poses each part as a whole, so a drawer left open shows only through these."""
    qpos = stream.message.field("qpos")
    rows = [np.frombuffer(data, dtype=dtype) for data, dtype in zip(
        qpos.field("data").to_pylist(), qpos.field("dtype").to_pylist(), strict=True)]  # fmt: skip
    if not rows or len({len(r) for r in rows}) != 1:
        return ""
    links = world.link_poses(parts, np.array(rows, dtype=np.float64))
    for frame, (parent, xyz, xyzw) in links.items():
        rec.send_columns(
            f"{entity}/tf/{rr.escape_entity_path_part(frame.removeprefix('object/'))}",
            indexes=stream.times(),
            columns=rr.Transform3D.columns(
                translation=xyz,
                quaternion=xyzw,
                parent_frame=repeated(parent, len(xyz)),
                child_frame=repeated(frame, len(xyz)),
            ),
        )
    return f"{len(links)} moving parts of fixtures posed by the joints" if links else ""
