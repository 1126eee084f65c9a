"""One topic as rerun's MCAP importer decoded it: Arrow columns and three times per message.

The native importer (``rerun.chunk.McapReader``) decodes every protobuf message it has the
schema of, ours included, into Arrow structs; a topic's chunks are gathered here once, and
each view reads the fields it needs as columns, never one Python object per message.

Our columns go on the timelines the importer creates (``message_log_time``,
``message_publish_time`` and the message's own ``timestamp``), so what we log lines up with
what it imported, and several streams of an episode line up with each other.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr
from rerun.chunk import Chunk

LOG_TIMELINE = "message_log_time"
PUBLISH_TIMELINE = "message_publish_time"
STAMP_TIMELINE = "timestamp"


def at(ns: np.ndarray) -> list[rr.TimeColumn]:
    """The same times on all three timelines (for what happened at a time rather than arrived at one)."""
    stamps = np.asarray(ns, dtype=np.int64).astype("datetime64[ns]")
    return [rr.TimeColumn(name, timestamp=stamps) for name in (LOG_TIMELINE, PUBLISH_TIMELINE, STAMP_TIMELINE)]


def stamp_ns(stamps: pa.Array) -> np.ndarray:
    """``google.protobuf.Timestamp`` structs as int64 nanoseconds (0 where a message has none)."""
    seconds = pc.fill_null(pc.struct_field(stamps, "seconds"), 0).to_numpy().astype(np.int64)
    nanos = pc.fill_null(pc.struct_field(stamps, "nanos"), 0).to_numpy().astype(np.int64)
    return seconds * 1_000_000_000 + nanos


def numbers(values: pa.Array) -> np.ndarray:
    """A numeric column as float64, NaN where a value is missing."""
    return pc.fill_null(pc.cast(values, pa.float64()), np.nan).to_numpy()


def scattered(n: int, rows: np.ndarray, values: np.ndarray) -> np.ndarray:
    """A column of ``n`` rows holding ``values`` at ``rows`` and NaN elsewhere (a series with gaps)."""
    column = np.full(n, np.nan)
    column[rows] = values
    return column


def groups(names: pa.Array) -> dict[str, np.ndarray]:
    """Indices of each distinct name, in order of first appearance."""
    encoded = pc.dictionary_encode(names)
    codes = encoded.indices.to_numpy(zero_copy_only=False)
    return {str(name): np.flatnonzero(codes == k) for k, name in enumerate(encoded.dictionary.to_pylist())}


@dataclass
class Stream:
    """A topic's rows in log-time order: the importer's component columns and the three times."""

    topic: str
    type_name: str
    log: np.ndarray
    publish: np.ndarray
    stamp: np.ndarray
    columns: pa.Table
    _joints: dict[str, np.ndarray] | None = field(default=None, repr=False)

    @classmethod
    def from_chunks(cls, topic: str, type_name: str, chunks: Iterable[Chunk]) -> Stream | None:
        """The temporal chunks of one topic joined and sorted by log time; None when there are none."""
        batches = [c.to_record_batch() for c in chunks if not c.is_static and c.num_rows]
        if not batches:
            return None
        table = pa.concat_tables(
            [pa.Table.from_batches([b.replace_schema_metadata(None)]) for b in batches], promote_options="permissive"
        )
        log = table.column(LOG_TIMELINE).cast(pa.int64()).to_numpy()
        if (np.diff(log) < 0).any():  # a file's chunks may overlap in time; most are in order already
            table = table.take(pc.sort_indices(table, [(LOG_TIMELINE, "ascending")]))
            log = table.column(LOG_TIMELINE).cast(pa.int64()).to_numpy()
        publish = table.column(PUBLISH_TIMELINE).cast(pa.int64()).to_numpy()
        stream = cls(topic, type_name, log, publish, publish, table)
        if STAMP_TIMELINE in table.column_names:
            stamp = table.column(STAMP_TIMELINE).cast(pa.int64()).fill_null(0).to_numpy()
        elif stream.has_message and "timestamp" in stream.message.type.names:
            stamp = stamp_ns(stream.message.field("timestamp"))
        else:
            stamp = np.zeros(len(publish), np.int64)
        stream.stamp = np.where(stamp > 0, stamp, publish)  # a message without a stamp is placed at its publication
        return stream

    def __len__(self) -> int:
        return len(self.log)

    @property
    def has_message(self) -> bool:
        return f"{self.type_name}:message" in self.columns.column_names

    @functools.cached_property
    def message(self) -> pa.StructArray:
        """The decoded messages (one struct per row), as the importer's protobuf decoder gave them."""
        return pc.list_flatten(self.columns.column(f"{self.type_name}:message")).combine_chunks()

    def component(self, name: str) -> pa.Array:
        """One importer component, one value per row (``InstancePoses3D:translations`` -> its first instance)."""
        return pc.list_element(self.columns.column(name), 0).combine_chunks()

    def joint_positions(self) -> dict[str, np.ndarray]:
        """JointStates positions by joint name (NaN where a message leaves a joint out)."""
        if self._joints is None:
            joints = self.message.field("joints")
            lengths = pc.list_value_length(joints).to_numpy(zero_copy_only=False)
            flat = pc.list_flatten(joints)
            names, positions = flat.field("name"), numbers(flat.field("position"))
            width = int(lengths[0]) if len(lengths) else 0
            encoded = pc.dictionary_encode(names)
            codes = encoded.indices.to_numpy(zero_copy_only=False)
            if width and (lengths == width).all():
                table_codes = codes.reshape(len(lengths), width)
                if (table_codes == table_codes[0]).all():  # every message names the same joints in one order
                    table = positions.reshape(len(lengths), width)
                    first = encoded.dictionary.take(pa.array(table_codes[0])).to_pylist()
                    self._joints = {str(n): table[:, k] for k, n in enumerate(first)}
                    return self._joints
            rows = pc.list_parent_indices(joints).to_numpy()
            self._joints = {  # joints come and go between messages
                name: scattered(len(self), rows[where], positions[where]) for name, where in groups(names).items()
            }
        return self._joints

    def times(self, rows: np.ndarray | slice | None = None) -> list[rr.TimeColumn]:
        """The three timelines of the rows (all of them by default), for ``send_columns``."""
        pick = slice(None) if rows is None else rows
        return [
            rr.TimeColumn(name, timestamp=values[pick].astype("datetime64[ns]"))
            for name, values in (
                (LOG_TIMELINE, self.log),
                (PUBLISH_TIMELINE, self.publish),
                (STAMP_TIMELINE, self.stamp),
            )
        ]
