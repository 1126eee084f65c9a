"""Low-dimensional topics as polars DataFrames, one row per message.

Each supported message type has a flattener that turns one message into a flat dict of
scalars (and fixed-length arrays where a vector is the natural unit, e.g. action values
or qpos). Wide, named columns (``panda_joint1.position``, ``cube.x``) make episodes
queryable with plain polars expressions; learners take the array columns as numpy.
Images are refused: they are read through ``EpisodeReader.messages``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import polars as pl

from roboreel.schemas.codec import array, message_time_ns, to_ns

from .records import EpisodeMessage

Row = dict[str, Any]
IMAGE_TYPES = frozenset(
    {"foxglove.RawImage", "foxglove.CompressedImage", "foxglove.CompressedVideo", "foxglove.PointCloud"}
)


def _pose(prefix: str, pose: Any) -> Row:
    p, q = pose.position, pose.orientation
    return {
        f"{prefix}x": p.x,
        f"{prefix}y": p.y,
        f"{prefix}z": p.z,
        f"{prefix}qx": q.x,
        f"{prefix}qy": q.y,
        f"{prefix}qz": q.z,
        f"{prefix}qw": q.w,
    }


def _joint_states(msg: Any) -> Row:
    row: Row = {}
    for joint in msg.joints:
        row[f"{joint.name}.position"] = joint.position
        row[f"{joint.name}.velocity"] = joint.velocity
        row[f"{joint.name}.effort"] = joint.effort
    return row


def _pose_in_frame(msg: Any) -> Row:
    return {"frame_id": msg.frame_id, **_pose("", msg.pose)}


def _action(msg: Any) -> Row:
    return {
        "space": msg.space,
        "source": msg.source,
        "values": list(msg.values),
        "gripper": msg.gripper,
        "obs_stamp": to_ns(msg.obs_stamp),
    }


def _policy_output(msg: Any) -> Row:
    return {**_action(msg.action), "skill_index": msg.skill_index, "obs_stamp": to_ns(msg.obs_stamp)}


def _task_status(msg: Any) -> Row:
    return {"task_id": msg.task_id, "success": msg.success, **{p.predicate: p.value for p in msg.predicates}}


def _object_states(msg: Any) -> Row:
    row: Row = {}
    for obj in msg.objects:
        row.update(_pose(f"{obj.name}.", obj.pose))
    return row


def _sim_state(msg: Any) -> Row:
    return {
        "time": msg.time,
        "qpos": array(msg.qpos).tolist(),
        "qvel": array(msg.qvel).tolist(),
        "act": array(msg.act).tolist(),
    }


def _teleop(msg: Any) -> Row:
    fields = ("vx", "vy", "vz", "wx", "wy", "wz", "gripper")
    return {"device": msg.device, **{f: getattr(msg, f) for f in fields}, "buttons": list(msg.buttons)}


def _frame_transforms(msg: Any) -> Row:
    row: Row = {}
    for tf in msg.transforms:
        t, q = tf.translation, tf.rotation
        name = f"{tf.parent_frame_id}->{tf.child_frame_id}."
        row.update({f"{name}x": t.x, f"{name}y": t.y, f"{name}z": t.z})
        row.update({f"{name}qx": q.x, f"{name}qy": q.y, f"{name}qz": q.z, f"{name}qw": q.w})
    return row


FLATTENERS: dict[str, Callable[[Any], Row]] = {
    "foxglove.JointStates": _joint_states,
    "foxglove.PoseInFrame": _pose_in_frame,
    "foxglove.FrameTransforms": _frame_transforms,
    "roboreel.Action": _action,
    "roboreel.PolicyOutput": _policy_output,
    "roboreel.TaskStatus": _task_status,
    "roboreel.ObjectStates": _object_states,
    "roboreel.SimState": _sim_state,
    "roboreel.TeleopCommand": _teleop,
}


def _as_fixed_arrays(frame: pl.DataFrame) -> pl.DataFrame:
    """List columns whose rows all have one length become Array columns (numpy-friendly)."""
    for name, dtype in frame.schema.items():
        if isinstance(dtype, pl.List) and dtype.inner.is_numeric() and len(frame):
            lengths = frame[name].list.len()
            if lengths.min() == lengths.max():
                frame = frame.with_columns(pl.col(name).list.to_array(int(lengths[0])))
    return frame


def messages_to_frame(type_name: str, messages: Iterable[EpisodeMessage]) -> pl.DataFrame:
    """Columns ``log_time``, ``publish_time``, ``timestamp`` (all ns) plus the type's own."""
    if type_name in IMAGE_TYPES:
        raise ValueError(f"{type_name} is not low-dimensional; iterate EpisodeReader.messages() for images")
    flatten = FLATTENERS.get(type_name)
    if flatten is None:
        raise ValueError(f"no table export for {type_name}; supported: {', '.join(sorted(FLATTENERS))}")
    rows = []
    for m in messages:
        rows.append(
            {
                "log_time": m.log_time,
                "publish_time": m.publish_time,
                "timestamp": message_time_ns(m.message) or m.publish_time,
                **flatten(m.message),
            }
        )
    if not rows:
        return pl.DataFrame(schema={"log_time": pl.Int64, "publish_time": pl.Int64, "timestamp": pl.Int64})
    return _as_fixed_arrays(pl.from_dicts(rows, infer_schema_length=None))
