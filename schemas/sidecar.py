"""Sidecar files: what is learned about a closed episode later, written beside it (ARCHITECTURE.md section 4).

A closed episode is never rewritten, so annotations (a skill run's segments, an imitation plan)
go to ``<episode>.<what>.mcap`` next to it: one topic of one message type, written whole or not
at all (aside, then moved in), without wall-clock time, so the same annotations give the same
bytes. ``reel view`` shows them beside the episode; the index and datasets leave them out.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from google.protobuf.message import Message
from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from .errors import RoboreelError
from .mcap_io import LIBRARY, register_protobuf_schema


class SidecarError(RoboreelError, ValueError):
    """A sidecar that cannot be read as one."""


def sidecar_path(episode: str | Path, what: str) -> Path:
    """``<dir>/<stem>.<what>.mcap`` for ``<dir>/<stem>.mcap``."""
    episode = Path(episode)
    return episode.with_name(f"{episode.name.removesuffix('.mcap')}.{what}.mcap")


def write_sidecar(path: str | Path, topic: str, messages: Sequence[tuple[int, Message]]) -> Path:
    """Write ``messages`` ((stamp ns, message), in order, all of one type) on ``topic`` into ``path``."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as f:
            writer = McapWriter(f, compression=CompressionType.NONE, enable_data_crcs=True)
            writer.start(profile="", library=LIBRARY)
            if messages:
                schema = register_protobuf_schema(writer, type(messages[0][1]))
                channel = writer.register_channel(topic, "protobuf", schema)
            for sequence, (stamp, message) in enumerate(messages):
                writer.add_message(channel, stamp, message.SerializeToString(), stamp, sequence)
            writer.finish()
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def read_sidecar(path: str | Path, topic: str, kind: type[Message], fix: str) -> list[Message]:
    """The ``kind`` messages on ``topic`` of the sidecar at ``path``, in the order written; ``fix`` says how to
    write it again when it is damaged or foreign."""
    path = Path(path)
    try:
        f = open(path, "rb")  # noqa: SIM115 (closed below, after the reading's own errors are told apart)
    except OSError as exc:
        raise SidecarError(f"{path}: cannot read it ({exc.strerror or exc})") from exc
    with f:
        try:
            return [kind.FromString(record.data) for _s, _c, record in make_reader(f).iter_messages(topics=[topic])]
        except Exception as exc:  # mcap's and protobuf's own errors (a seek past a cut end too): damaged or foreign
            raise SidecarError(f"{path}: not a {kind.DESCRIPTOR.name} sidecar ({exc}); {fix}") from exc
