"""What reading an episode yields, one record per message: decoded or as its raw bytes.

Its own module so the table exports (``frames``) can name it while the reader offers them
(``EpisodeReader.to_polars``) without the two importing each other.
"""

from __future__ import annotations

from typing import Any, NamedTuple


class EpisodeMessage(NamedTuple):
    topic: str
    log_time: int
    publish_time: int
    message: Any  # a protobuf message


class RawMessage(NamedTuple):
    topic: str
    type_name: str
    log_time: int
    publish_time: int
    data: bytes
