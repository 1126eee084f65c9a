"""An imitation plan beside its video: ORION's Open-world Object Graphs, one a keyframe, in ``<video>.plan.mcap``.

Each ``roboreel.ObjectGraph`` on ``annotations/plan`` is stamped with its keyframe's frame stamp,
so ``reel view`` places the keyframes on the video's own timeline; the clouds and trajectories
are ``Tensor`` fields (bytes with a dtype and shape), in the table's frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from . import codec
from . import sidecar as sidecars
from .messages import ObjectGraph
from .sidecar import SidecarError

TOPIC = "annotations/plan"
WHAT = "plan"

__all__ = ["TOPIC", "ObjectGraph", "SidecarError", "plan_path", "read_plan", "write_plan"]


def plan_path(video: str | Path, variant: str = "lk") -> Path:
    """``<dir>/<stem>.plan.mcap`` for the video episode ``<dir>/<stem>.mcap``; another ``variant`` of the plan beside
    it as ``.plan-<variant>.mcap`` (``flow``: its keypoints carried by dense optical flow, the baseline; ``colour``:
    its objects localized by colour)."""
    return sidecars.sidecar_path(video, WHAT if variant == "lk" else f"{WHAT}-{variant}")


def write_plan(path: str | Path, graphs: Sequence[ObjectGraph]) -> Path:
    """Write ``graphs`` (in keyframe order) to ``path``, whole or not at all."""
    path = Path(path)
    order = [g.keyframe for g in graphs]
    if order != list(range(len(graphs))):
        raise SidecarError(f"{path}: the graphs' keyframes are {order}; a plan numbers them 0, 1, ... in order")
    return sidecars.write_sidecar(path, TOPIC, [(codec.to_ns(g.timestamp), g) for g in graphs])


def read_plan(path: str | Path) -> list[ObjectGraph]:
    """The object graphs of a plan sidecar, in keyframe order."""
    graphs = sidecars.read_sidecar(path, TOPIC, ObjectGraph, "build it again with `reel imitate`")
    return sorted(graphs, key=lambda g: g.keyframe)
