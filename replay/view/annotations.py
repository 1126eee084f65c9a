"""Annotations kept next to an episode: skill segments, plans, policy outputs (ARCHITECTURE.md section 4).

A closed episode is never rewritten, so whatever is learned about it later lives in sidecar
MCAP files beside it, ``<episode>.<what>.mcap`` (``pick-s0001.skills.mcap``), with typed
messages on the registry's topics (``annotations/skills``, ``<robot>/policy_output``, ...).
The view imports each sidecar like the episode, on the same timelines.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr

from .streams import Stream, at, numbers, stamp_ns


def sidecars(episode: Path) -> list[Path]:
    """The closed sidecar files of ``episode`` (``<stem>.*.mcap``), in name order."""
    stem = episode.name.removesuffix(".mcap")
    return sorted(p for p in episode.parent.glob(f"{stem}.*.mcap") if p != episode)


def skill_segments(rec: rr.RecordingStream, entity: str, stream: Stream) -> str:
    """Each segment as a state of the skill timeline track (its label over its span), the active skill index over
    its span (a step series) and its label at its start (a text line)."""
    message = stream.message
    starts, ends = stamp_ns(message.field("start")), stamp_ns(message.field("end"))
    index = numbers(message.field("skill_index"))
    # The series steps to the skill at its start and back to -1 (no skill) at its end; a segment's end comes before
    # a start at the same time, so segments that meet leave no gap.
    times = np.concatenate([ends, starts])
    values = np.concatenate([np.full(len(ends), -1.0), index])
    order = np.argsort(times, kind="stable")
    rec.send_columns(
        f"{entity}/skill_index", indexes=at(times[order]), columns=rr.Scalars.columns(scalars=values[order])
    )
    labels = [label or f"skill {i:g}" for label, i in zip(message.field("label").to_pylist(), index, strict=True)]
    states = np.array([*[""] * len(ends), *labels], dtype=object)[order]  # "" ends a state in the track
    track = rr.StateChange.columns(state=list(states))
    rec.send_columns(f"{entity}/skill", indexes=at(times[order]), columns=track)
    first = np.argsort(starts, kind="stable")
    texts = rr.TextLog.columns(text=[labels[i] for i in first])
    rec.send_columns(f"{entity}/labels", indexes=at(starts[first]), columns=texts)
    return f"{len(stream)} skill segments"
