"""One topic's messages with their three times, read once and shared by everything the view logs.

Our columns go on the timelines rerun's MCAP importer creates (``message_log_time``,
``message_publish_time`` and the message's own ``timestamp``), so what we log lines up with
what it imported, and several streams of an episode line up with each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rerun as rr

LOG_TIMELINE = "message_log_time"
PUBLISH_TIMELINE = "message_publish_time"
STAMP_TIMELINE = "timestamp"


def at(ns: np.ndarray) -> list[rr.TimeColumn]:
    """The same times on all three timelines (for what happened at a time rather than arrived at one)."""
    stamps = np.asarray(ns, dtype=np.int64).astype("datetime64[ns]")
    return [rr.TimeColumn(name, timestamp=stamps) for name in (LOG_TIMELINE, PUBLISH_TIMELINE, STAMP_TIMELINE)]


@dataclass
class Stream:
    """A topic's decoded messages, in log-time order."""

    topic: str
    type_name: str
    log: list[int] = field(default_factory=list)
    publish: list[int] = field(default_factory=list)
    stamp: list[int] = field(default_factory=list)
    messages: list[Any] = field(default_factory=list)
    _joints: dict[str, np.ndarray] | None = field(default=None, repr=False)

    def add(self, log_time: int, publish_time: int, stamp: int | None, message: Any) -> None:
        self.log.append(log_time)
        self.publish.append(publish_time)
        self.stamp.append(publish_time if stamp is None else stamp)
        self.messages.append(message)

    def __len__(self) -> int:
        return len(self.messages)

    def in_log_order(self) -> Stream:
        """The stream sorted by log time (read in file order, a foreign file's topic may be out of order)."""
        log = np.asarray(self.log)
        if len(log) < 2 or (np.diff(log) >= 0).all():
            return self
        order = np.argsort(log, kind="stable")
        pick = [list(np.asarray(values, dtype=object)[order]) for values in (self.log, self.publish, self.stamp)]
        return Stream(self.topic, self.type_name, *pick, [self.messages[i] for i in order])

    def joint_positions(self) -> dict[str, np.ndarray]:
        """JointStates positions by joint name (NaN where a message leaves a joint out)."""
        if self._joints is None:
            names = tuple(j.name for j in self.messages[0].joints) if self.messages else ()
            rows = [[j.position for j in m.joints] for m in self.messages]
            if all(len(r) == len(names) for r in rows) and all(
                tuple(j.name for j in m.joints) == names for m in self.messages
            ):
                table = np.array(rows, dtype=float).reshape(len(rows), len(names))
                self._joints = {name: table[:, k] for k, name in enumerate(names)}
            else:  # joints come and go between messages
                columns: dict[str, np.ndarray] = {}
                for i, m in enumerate(self.messages):
                    for j in m.joints:
                        columns.setdefault(j.name, np.full(len(self.messages), np.nan))[i] = j.position
                self._joints = columns
        return self._joints

    def times(self, rows: slice | None = None) -> list[rr.TimeColumn]:
        """The three timelines of the messages (or of ``rows`` of them), for ``send_columns``."""
        pick = rows or slice(None)
        return [
            rr.TimeColumn(name, timestamp=np.asarray(values[pick], dtype=np.int64).astype("datetime64[ns]"))
            for name, values in (
                (LOG_TIMELINE, self.log),
                (PUBLISH_TIMELINE, self.publish),
                (STAMP_TIMELINE, self.stamp),
            )
        ]
