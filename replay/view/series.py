"""Time series of the low-dimensional topics: joints, gripper, actions, task predicates, operator input, drops.

rerun's MCAP importer keeps these as raw protobuf structs, which it cannot plot; each
series is sent in one ``send_columns`` call, never one ``log`` per message.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import rerun as rr

from .streams import Stream

#: Names of an action's values by action space (DESIGN.md section 5); other spaces number them.
ACTION_DIMENSIONS = {
    "ee_delta": ("dx", "dy", "dz", "droll", "dpitch", "dyaw"),
    "ee_pose": ("x", "y", "z", "qw", "qx", "qy", "qz"),
    "joint_position": tuple(f"q{i}" for i in range(1, 8)),
}
TELEOP_FIELDS = ("vx", "vy", "vz", "wx", "wy", "wz", "gripper")


def send_series(rec: rr.RecordingStream, entity: str, stream: Stream, values: Sequence[float], rows=None) -> None:
    rec.send_columns(entity, indexes=stream.times(rows), columns=rr.Scalars.columns(scalars=np.asarray(values, float)))


def _columns(rec: rr.RecordingStream, base: str, stream: Stream, table: Mapping[str, Sequence[float]]) -> list[str]:
    for name, values in table.items():
        path = "/".join(rr.escape_entity_path_part(part) for part in name.split("/"))
        send_series(rec, f"{base}/{path}", stream, values)
    return list(table)


def joint_series(rec: rr.RecordingStream, base: str, stream: Stream) -> str:
    """Positions of every joint the messages name (a joint missing from a message leaves a gap)."""
    names = _columns(rec, base, stream, stream.joint_positions())
    return f"series of {len(names)} joint positions"


def action_series(rec: rr.RecordingStream, base: str, stream: Stream) -> str:
    """Each action dimension, named by its space, plus the gripper; a change of space starts new series."""
    table: dict[str, list[float]] = {}
    for i, msg in enumerate(stream.messages):
        msg = getattr(msg, "action", msg)  # a PolicyOutput carries its Action
        names = ACTION_DIMENSIONS.get(msg.space, ())
        for k, value in enumerate(msg.values):
            name = f"{msg.space}/{names[k] if k < len(names) else k}"
            table.setdefault(name, [np.nan] * len(stream))[i] = value
        table.setdefault("gripper", [np.nan] * len(stream))[i] = msg.gripper
    names = _columns(rec, base, stream, table)
    return f"series of {len(names)} action dimensions"


def task_series(rec: rr.RecordingStream, base: str, stream: Stream) -> str:
    """Every goal predicate (1 true, 0 false) and success."""
    table: dict[str, list[float]] = {"success": [float(m.success) for m in stream.messages]}
    for i, msg in enumerate(stream.messages):
        for p in msg.predicates:
            table.setdefault(p.predicate, [np.nan] * len(stream))[i] = float(p.value)
    names = _columns(rec, base, stream, table)
    return f"series of {len(names) - 1} predicates and success"


def teleop_series(rec: rr.RecordingStream, base: str, stream: Stream) -> str:
    _columns(rec, base, stream, {f: [getattr(m, f) for m in stream.messages] for f in TELEOP_FIELDS})
    return "series of the device's axes and gripper"


def drop_series(rec: rr.RecordingStream, base: str, stream: Stream) -> str:
    """The recorder's per-topic drop and gap counts, at the moment the episode ended, with the outcome."""
    outcome = stream.messages[-1]
    last = slice(len(stream) - 1, len(stream))
    counts = {f"dropped/{t}": n for t, n in outcome.dropped.items()} | {f"gaps/{t}": n for t, n in outcome.gaps.items()}
    for name, n in counts.items():
        send_series(rec, f"{base}/{name}", stream, [float(n)], rows=last)
    text = f"outcome: {outcome.outcome}" + (f" ({outcome.reason})" if outcome.reason else "")
    rec.send_columns(f"{base}/outcome", indexes=stream.times(last), columns=rr.TextLog.columns(text=[text]))
    lost = sum(counts.values())
    return f"outcome and {lost} drops + gaps over {len(counts)} topics" if counts else "outcome (no drops or gaps)"
