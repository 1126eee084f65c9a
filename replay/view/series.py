"""Time series of the low-dimensional topics: joints, gripper, actions, task predicates, operator input; and the
outcome, as text.

rerun's MCAP importer keeps these as raw protobuf structs, which it cannot plot; each
series is read from those structs as a column and sent in one ``send_columns`` call.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr

from roboreel.schemas.command import HOLD

from .streams import Stream, groups, numbers, scattered

#: Names of an action's values by action space (ARCHITECTURE.md section 5); other spaces number them.
ACTION_DIMENSIONS = {
    "ee_delta": ("dx", "dy", "dz", "droll", "dpitch", "dyaw"),
    "ee_pose": ("x", "y", "z", "qw", "qx", "qy", "qz"),
    "joint_position": tuple(f"q{i}" for i in range(1, 8)),
}
TELEOP_FIELDS = ("vx", "vy", "vz", "wx", "wy", "wz", "gripper")

#: How a series report says it logged a skill track (a policy that ran skills; the layout gives it a panel).
SKILL_CHANGES = "skill changes"


def send_series(rec: rr.RecordingStream, entity: str, stream: Stream, values: np.ndarray, rows=None) -> None:
    rec.send_columns(entity, indexes=stream.times(rows), columns=rr.Scalars.columns(scalars=np.asarray(values, float)))


def _columns(rec: rr.RecordingStream, base: str, stream: Stream, table: Mapping[str, np.ndarray]) -> list[str]:
    for name, values in table.items():
        path = "/".join(rr.escape_entity_path_part(part) for part in name.split("/"))
        send_series(rec, f"{base}/{path}", stream, values)
    return list(table)


def joint_series(rec: rr.RecordingStream, base: str, stream: Stream) -> str:
    """Positions of every joint the messages name (a joint missing from a message leaves a gap)."""
    names = _columns(rec, base, stream, stream.joint_positions())
    return f"series of {len(names)} joint positions"


def action_table(actions: pa.StructArray) -> dict[str, np.ndarray]:
    """Each action dimension, named by its space, plus the gripper; rows of another space are NaN. A ``hold`` (a
    lock-step answer with no target) has no values: its rows stay NaN."""
    n = len(actions)
    values = actions.field("values")
    table: dict[str, np.ndarray] = {}
    gripper = numbers(actions.field("gripper")).astype(float)
    for space, rows in groups(actions.field("space")).items():
        if space == HOLD:
            gripper[rows] = np.nan
            continue
        names = ACTION_DIMENSIONS.get(space, ())
        picked = values.take(pa.array(rows))
        lengths = pc.list_value_length(picked).to_numpy(zero_copy_only=False)
        flat = numbers(pc.list_flatten(picked))
        width = int(lengths.max()) if len(lengths) else 0
        if (lengths == width).all():
            block = flat.reshape(len(rows), width)
        else:  # a space whose actions vary in length: pad with NaN
            block = np.full((len(rows), width), np.nan)
            offsets = np.concatenate([[0], np.cumsum(lengths)])
            for i, (a, b) in enumerate(itertools.pairwise(offsets)):
                block[i, : b - a] = flat[a:b]
        for k in range(width):
            table[f"{space}/{names[k] if k < len(names) else k}"] = scattered(n, rows, block[:, k])
    table["gripper"] = gripper
    return table


def action_series(rec: rr.RecordingStream, base: str, stream: Stream) -> str:
    """An Action's dimensions, or those of the Action a PolicyOutput carries."""
    message = stream.message
    actions = message.field("action") if "action" in message.type.names else message
    names = _columns(rec, base, stream, action_table(actions))
    shown = f"series of {len(names)} action dimensions"
    if "skill_index" in message.type.names:
        skills = numbers(message.field("skill_index"))
        if (skills >= 0).any():  # a hierarchical policy: which skill it ran, as a timeline track
            changes = np.flatnonzero(np.diff(skills, prepend=np.nan) != 0)
            states = [f"skill {i:g}" if i >= 0 else "" for i in skills[changes]]
            track = rr.StateChange.columns(state=states)
            rec.send_columns(f"{base}/skill", indexes=stream.times(changes), columns=track)
            shown += f"; {len(changes)} {SKILL_CHANGES}"
    return shown


def task_series(rec: rr.RecordingStream, base: str, stream: Stream) -> str:
    """Every goal predicate (1 true, 0 false) and success."""
    message = stream.message
    table = {"success": numbers(message.field("success"))}
    predicates = message.field("predicates")
    rows = pc.list_parent_indices(predicates).to_numpy()
    flat = pc.list_flatten(predicates)
    values = numbers(flat.field("value"))
    for name, where in groups(flat.field("predicate")).items():
        table[name] = scattered(len(stream), rows[where], values[where])
    names = _columns(rec, base, stream, table)
    return f"series of {len(names) - 1} predicates and success"


def teleop_series(rec: rr.RecordingStream, base: str, stream: Stream) -> str:
    message = stream.message
    _columns(rec, base, stream, {f: numbers(message.field(f)) for f in TELEOP_FIELDS})
    return "series of the device's axes and gripper"


def outcome_log(rec: rr.RecordingStream, base: str, stream: Stream) -> str:
    """The outcome as a text line at the episode's end, and a warning line for each topic the recorder dropped
    messages of or saw gaps in (a count at one instant is a line of text, not a plot)."""
    outcome = stream.message[len(stream) - 1].as_py()
    counts = [(kind, topic, n) for kind in ("dropped", "gaps") for topic, n in outcome.get(kind) or () if n]
    lines = [f"outcome: {outcome['outcome']}" + (f" ({outcome['reason']})" if outcome.get("reason") else "")]
    lines += [f"{kind} {n} on {topic}" for kind, topic, n in counts]
    levels = [rr.TextLogLevel.INFO] + [rr.TextLogLevel.WARN] * len(counts)
    at_end = stream.times(np.full(len(lines), len(stream) - 1))
    rec.send_columns(f"{base}/outcome", indexes=at_end, columns=rr.TextLog.columns(text=lines, level=levels))
    lost = sum(n for _, _, n in counts)
    return f"outcome and {lost} drops + gaps over {len(counts)} topics (text)" if counts else "outcome (text, no drops)"
