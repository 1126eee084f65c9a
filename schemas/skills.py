"""Skill segments kept beside an episode, in a sidecar ``<episode>.skills-<source>.mcap``.

A closed episode is never rewritten (ARCHITECTURE.md section 4), so what is learned about its
phases later, by the scripted expert that recorded it (``skills-expert``) or by a discovery
run (``skills-<run id>``), lives next to it as ``roboreel.SkillSegment`` messages on
``annotations/skills``, one per segment, logged at the segment's start. ``reel view`` shows
each sidecar as a track of its own; learners read them back with ``read_segments``.

A sidecar holds only what it is given, written in one order, without wall-clock time: the
same segments give the same bytes, so a seeded discovery run can be checked by comparing
files.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from . import codec
from .errors import RoboreelError
from .mcap_io import LIBRARY, register_protobuf_schema
from .messages import MESSAGE_TYPES

TOPIC = "annotations/skills"
#: The sidecar source of the phases the scripted expert acted in while it recorded the episode.
EXPERT = "expert"
_SEGMENT = MESSAGE_TYPES["roboreel.SkillSegment"]


class SidecarError(RoboreelError, ValueError):
    """A skill sidecar that cannot be read as one."""


@dataclass(frozen=True)
class Segment:
    """One stretch of an episode done by one skill: log times ``start_ns`` .. ``end_ns`` (the next segment's start,
    or the episode's last step)."""

    start_ns: int
    end_ns: int
    skill_index: int
    label: str = ""


def sidecar_path(episode: str | Path, source: str) -> Path:
    """``<dir>/<stem>.skills-<source>.mcap`` for ``<dir>/<stem>.mcap``."""
    episode = Path(episode)
    return episode.with_name(f"{episode.name.removesuffix('.mcap')}.skills-{source}.mcap")


def write_segments(path: str | Path, episode_id: str, segments: Sequence[Segment]) -> Path:
    """Write ``segments`` of episode ``episode_id`` to ``path``, whole or not at all (written aside, then moved in)."""
    path = Path(path)
    for before, after in itertools.pairwise(segments):
        if after.start_ns < before.start_ns:
            raise SidecarError(f"{path}: segments out of order ({before.start_ns} then {after.start_ns})")
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as f:
            writer = McapWriter(f, compression=CompressionType.NONE, enable_data_crcs=True)
            writer.start(profile="", library=LIBRARY)
            channel = writer.register_channel(TOPIC, "protobuf", register_protobuf_schema(writer, _SEGMENT))
            for sequence, segment in enumerate(segments):
                message = _SEGMENT(episode_id=episode_id, skill_index=segment.skill_index, label=segment.label)
                codec.set_ns(message.timestamp, segment.start_ns)
                codec.set_ns(message.start, segment.start_ns)
                codec.set_ns(message.end, segment.end_ns)
                stamp = segment.start_ns
                writer.add_message(channel, stamp, message.SerializeToString(), stamp, sequence)
            writer.finish()
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def read_segments(path: str | Path) -> list[Segment]:
    """The segments of a skill sidecar, in order of their start."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            rows = []
            for _schema, _channel, record in make_reader(f).iter_messages(topics=[TOPIC]):
                message = _SEGMENT.FromString(record.data)
                rows.append(
                    Segment(codec.to_ns(message.start), codec.to_ns(message.end), message.skill_index, message.label)
                )
    except OSError as exc:
        raise SidecarError(f"{path}: cannot read it ({exc.strerror or exc})") from exc
    except Exception as exc:  # mcap's and protobuf's own errors: a damaged or foreign file
        raise SidecarError(f"{path}: not a skill sidecar ({exc}); write it again with `reel discover`") from exc
    return sorted(rows, key=lambda s: s.start_ns)
