"""The 3D scene rerun's importer cannot build alone: the robot, its TCP path, objects and metric depth.

Everything is placed through rerun's named transform frames, the ones the importer already
uses for our Foxglove topics: ``<robot>/tf`` (FrameTransforms) puts the robot base and the
cameras in ``world``; a camera's calibration becomes a pinhole from ``<camera>`` to
``<camera>_image_plane``, where its images live. We add the frames it cannot know: each
URDF joint (rerun's URDF loader draws the links' meshes, posed here by the recorded joint
values) and each object; depth becomes a ``DepthImage`` in the image plane, which rerun
shows with its metric scale and back-projects into a point cloud in the 3D view.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr

from roboreel.control.assets import panda, use_ros_package_path

from .streams import Stream

WORLD_FRAME = "world"
#: rerun 0.41's MCAP importer names a calibrated camera's image plane this way.
IMAGE_PLANE = "{frame}_image_plane"
#: Robot descriptions by the episode's ``robot`` name.
ROBOTS = {"panda": lambda: panda().urdf}
DEPTH_FORMATS = {"16UC1": (rr.ChannelDatatype.U16, 1000.0), "32FC1": (rr.ChannelDatatype.F32, 1.0)}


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
        describe = ROBOTS.get(robot)
        return cls(describe(), entity) if describe else None

    def log_model(self, rec: rr.RecordingStream) -> None:
        self.tree.log_urdf_to_recording(rec)

    def pose_joints(self, rec: rr.RecordingStream, tf_entity: str, stream: Stream) -> list[str]:
        """One transform per message for every joint the messages name; returns the joints posed."""
        values = stream.joint_positions()
        posed = []
        for name, series in values.items():
            joint = self.tree.get_joint_by_name(name)
            if joint is None or np.isnan(series).any():
                continue
            columns = joint.compute_transform_columns(series, clamp=False)
            rec.send_columns(f"{tf_entity}/{name}", indexes=stream.times(), columns=columns)
            posed.append(name)
        return posed


def tcp_path(rec: rr.RecordingStream, entity: str, stream: Stream) -> str:
    """The whole path as one line (static) and the current TCP as a point, in the pose's own frame."""
    positions = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for m in stream.messages])
    frame = stream.messages[0].frame_id or WORLD_FRAME
    rec.log(f"{entity}/path", rr.LineStrips3D([positions], radii=0.002), rr.CoordinateFrame(frame), static=True)
    rec.log(f"{entity}/now", rr.CoordinateFrame(frame), static=True)
    rec.send_columns(f"{entity}/now", indexes=stream.times(), columns=rr.Points3D.columns(positions=positions))
    return f"path of {len(positions)} poses in {frame}"


def object_poses(rec: rr.RecordingStream, entity: str, stream: Stream) -> str:
    """Each object's pose as a frame of its own, drawn as axes with its name."""
    tracks: dict[str, tuple[list[int], list[list[float]], list[list[float]]]] = {}
    for i, msg in enumerate(stream.messages):
        for obj in msg.objects:
            rows, xyz, xyzw = tracks.setdefault(obj.name, ([], [], []))
            p, q = obj.pose.position, obj.pose.orientation
            rows.append(i)
            xyz.append([p.x, p.y, p.z])
            xyzw.append([q.x, q.y, q.z, q.w])
    parent = stream.messages[0].frame_id or WORLD_FRAME
    for name, (rows, xyz, xyzw) in tracks.items():
        frame, part = f"object/{name}", rr.escape_entity_path_part(name)
        rec.log(
            f"{entity}/{part}",
            rr.Points3D([[0.0, 0.0, 0.0]], labels=[name], radii=0.005),
            rr.TransformAxes3D(0.05),
            rr.CoordinateFrame(frame),
            static=True,
        )
        times = stream.times(np.asarray(rows)) if len(rows) != len(stream) else stream.times()
        rec.send_columns(
            f"{entity}/tf/{part}",
            indexes=times,
            columns=rr.Transform3D.columns(
                translation=xyz, quaternion=xyzw, parent_frame=[parent] * len(rows), child_frame=[frame] * len(rows)
            ),
        )
    return f"poses of {len(tracks)} objects"


def depth_images(rec: rr.RecordingStream, entity: str, stream: Stream, *, first: bool = True) -> str | None:
    """Depth frames as DepthImage with their metric scale, sent as they are stored (never decoded); ``first``
    when this is a topic's first batch, which also logs the scale and the frame."""
    head = stream.messages[0]
    known = DEPTH_FORMATS.get(head.encoding)
    if known is None:
        return None
    datatype, meter = known
    if first:
        rec.log(
            entity,
            rr.DepthImage.from_fields(meter=meter, colormap="turbo"),
            rr.CoordinateFrame(IMAGE_PLANE.format(frame=head.frame_id)),
            static=True,
        )
    formats = [
        rr.components.ImageFormat(width=m.width, height=m.height, channel_datatype=datatype) for m in stream.messages
    ]
    buffers = [np.frombuffer(m.data, dtype=np.uint8) for m in stream.messages]
    rec.send_columns(entity, indexes=stream.times(), columns=rr.DepthImage.columns(buffer=buffers, format=formats))
    return f"metric depth ({head.encoding}, 1 m = {meter:g}) and its point cloud"
