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

from roboreel.schemas import codec
from roboreel.schemas.plan import read_plan

from .streams import LOG_TIMELINE, PUBLISH_TIMELINE, STAMP_TIMELINE, Stream, at, numbers, stamp_ns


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


def plan_graphs(rec: rr.RecordingStream, entity: str, path: Path) -> str:
    """An imitation plan (``schemas.plan``), each keyframe's object graph at its stamp, in the table's frame: every
    object's coloured cloud, the keypoints' trajectories to the next keyframe, the contacts as lines between the
    objects' centres, and a line of text that says the keyframe and its contacts."""
    graphs = read_plan(path)
    for graph in graphs:
        stamp = np.datetime64(codec.to_ns(graph.timestamp), "ns")
        for timeline in (LOG_TIMELINE, PUBLISH_TIMELINE, STAMP_TIMELINE):
            rec.set_time(timeline, timestamp=stamp)
        centres = {}
        for node in graph.objects:
            points = codec.array(node.points)
            rec.log(f"{entity}/objects/{rr.escape_entity_path_part(node.name)}",
                    rr.Points3D(points, colors=codec.array(node.colors), radii=0.002))  # fmt: skip
            if len(points):
                centres[node.name] = points.mean(axis=0)
        tracks = [path[np.isfinite(path).all(axis=1)] for path in (codec.array(p.trajectory) for p in graph.points)]
        rec.log(f"{entity}/tracks", rr.LineStrips3D([t for t in tracks if len(t) > 1], radii=0.001))
        edges = [(c.a, c.b) for c in graph.contacts if c.a in centres and c.b in centres]
        lines = [[centres[a], centres[b]] for a, b in edges]
        rec.log(f"{entity}/contacts", rr.LineStrips3D(lines, labels=[f"{a} - {b}" for a, b in edges], radii=0.003))
        touching = ", ".join(f"{c.a} - {c.b}" for c in graph.contacts) or "no contact"
        rec.log(f"{entity}/keyframes", rr.TextLog(f"keyframe {graph.keyframe} (frame {graph.frame}): {touching}"))
    rec.reset_time()
    return f"{len(graphs)} keyframes' object graphs (clouds, keypoint tracks, contacts)"
