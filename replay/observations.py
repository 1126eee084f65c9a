"""What the robot had published at given moments of an episode: its latest message per stream at each stamp.

A recorded action answers the observation at its ``obs_stamp``; training (``learn.data``)
and the policy debugger (``reel debug --policy``) both ask "what did the robot's topics
hold then?", as a map from stream (``ee_pose``, ``cameras/agentview/rgb/compressed``, ...)
to the latest message at or before the stamp, the same shape a policy node holds live.
Messages are decoded only where a stamp reads them.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping

import numpy as np
from google.protobuf.message import Message

from .episode_reader import EpisodeReader


class _Stream:
    def __init__(self, reader: EpisodeReader, topic: str) -> None:
        self._reader = reader
        self._raws = sorted(reader.iter_raw(topic), key=lambda r: r.publish_time)
        self.stamps = np.array([r.publish_time for r in self._raws], dtype=np.int64)
        self._decoded: dict[int, Message] = {}

    def at(self, index: int) -> Message:
        if index not in self._decoded:
            self._decoded[index] = self._reader.decode(self._raws[index])
        return self._decoded[index]


class _Observation(Mapping[str, Message]):
    """The streams' messages at one stamp, decoded when looked up."""

    def __init__(self, streams: dict[str, _Stream], index: dict[str, int]) -> None:
        self._streams, self._index = streams, index

    def __getitem__(self, stream: str) -> Message:
        return self._streams[stream].at(self._index[stream])

    def __iter__(self) -> Iterator[str]:
        return iter(self._index)

    def __len__(self) -> int:
        return len(self._index)


#: Streams that do not change in an episode (the robot's base in the world): before the first message a stamp falls,
#: the first one stands in. Episodes recorded before transforms carried their stamps filed them at arrival.
STATIC = ("tf",)


def observations_at(
    reader: EpisodeReader, robot: str, streams: Iterable[str], stamps: np.ndarray
) -> Iterator[Mapping[str, Message]]:
    """For each stamp (ns), ``stream -> latest message`` of the streams the episode has (a stream with nothing at or
    before the stamp is left out, but for the ``STATIC`` ones)."""
    topics = {t.topic for t in reader.topics()}
    recorded = {s: _Stream(reader, f"{robot}/{s}") for s in streams if f"{robot}/{s}" in topics}
    latest = {s: np.searchsorted(st.stamps, stamps, side="right") - 1 for s, st in recorded.items()}
    for s in STATIC:
        if s in latest and len(recorded[s].stamps):
            latest[s] = np.maximum(latest[s], 0)
    for step in range(len(stamps)):
        yield _Observation(recorded, {s: int(i[step]) for s, i in latest.items() if i[step] >= 0})


def robot_streams(reader: EpisodeReader, robot: str) -> list[str]:
    """The streams (topics without the ``<robot>/`` prefix) the episode recorded of ``robot``."""
    prefix = f"{robot}/"
    return [t.topic[len(prefix) :] for t in reader.topics() if t.topic.startswith(prefix)]
