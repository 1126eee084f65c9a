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
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from . import codec
from . import sidecar as sidecars
from .messages import MESSAGE_TYPES
from .sidecar import SidecarError

__all__ = ["EXPERT", "TOPIC", "Segment", "SidecarError", "read_segments", "sidecar_path", "write_segments"]

TOPIC = "annotations/skills"
#: The sidecar source of the phases the scripted expert acted in while it recorded the episode.
EXPERT = "expert"
_SEGMENT = MESSAGE_TYPES["roboreel.SkillSegment"]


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
    return sidecars.sidecar_path(episode, f"skills-{source}")


def write_segments(path: str | Path, episode_id: str, segments: Sequence[Segment]) -> Path:
    """Write ``segments`` of episode ``episode_id`` to ``path``, whole or not at all (written aside, then moved in)."""
    path = Path(path)
    for before, after in itertools.pairwise(segments):
        if after.start_ns < before.start_ns:
            raise SidecarError(f"{path}: segments out of order ({before.start_ns} then {after.start_ns})")
    messages = []
    for segment in segments:
        message = _SEGMENT(episode_id=episode_id, skill_index=segment.skill_index, label=segment.label)
        codec.set_ns(message.timestamp, segment.start_ns)
        codec.set_ns(message.start, segment.start_ns)
        codec.set_ns(message.end, segment.end_ns)
        messages.append((segment.start_ns, message))
    return sidecars.write_sidecar(path, TOPIC, messages)


def read_segments(path: str | Path) -> list[Segment]:
    """The segments of a skill sidecar, in order of their start."""
    messages = sidecars.read_sidecar(path, TOPIC, _SEGMENT, "write it again with `reel discover`")
    rows = [Segment(codec.to_ns(m.start), codec.to_ns(m.end), m.skill_index, m.label) for m in messages]
    return sorted(rows, key=lambda s: s.start_ns)
