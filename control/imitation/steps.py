"""What a plan asks the robot to do, step by step: which object to move, relative to which, from which keyframe.

Between two keyframes of an ORION plan one object moves the most: the target, taken by the
distance its cloud's centre travels. The reference is the object whose contacts with the target
change between the two keyframes (the plate the cube comes to rest on); without one, the step
moves the target in the table's frame. A step is done with the grip the hand had at its start
keyframe (closed: the target is carried). Executing, the robot's current scene is matched to a
keyframe by its contacts between objects, the hand left out: the first keyframe whose contact set
is the observed one is where the plan goes on from (a scene matching none says so).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from roboreel.schemas import codec
from roboreel.schemas.messages import ObjectGraph

HAND = "hand"
#: m: an object whose cloud's centre moves less than this between two keyframes has not moved (tracking noise, the
#: hand brushing it)
MOVED = 0.02


@dataclass(frozen=True)
class Step:
    keyframe: int  # the step runs from this keyframe to the next
    target: str  # the object moved
    reference: str | None  # the object the target's motion is relative to (None: the table)
    carried: bool  # the hand's grip is closed over the target: it is grasped and carried


def object_contacts(graph: ObjectGraph) -> frozenset[frozenset[str]]:
    """The graph's contacts between objects (the hand's left out), unordered pairs."""
    return frozenset(frozenset((c.a, c.b)) for c in graph.contacts if HAND not in (c.a, c.b))


def centres(graph: ObjectGraph) -> dict[str, np.ndarray]:
    return {o.name: codec.array(o.points).mean(axis=0) for o in graph.objects if len(codec.array(o.points))}


def steps(graphs: list[ObjectGraph]) -> list[Step]:
    """A step for each pair of consecutive keyframes in which an object moves."""
    out = []
    for before, after in itertools.pairwise(graphs):
        start, end = centres(before), centres(after)
        moved = {n: float(np.linalg.norm(end[n] - start[n])) for n in start if n in end}
        target = max(moved, key=moved.get) if moved else None
        if target is None or moved[target] < MOVED:
            continue
        changed = object_contacts(before) ^ object_contacts(after)
        partners = sorted(n for pair in changed if target in pair for n in pair if n != target)
        touched = {c.a if c.b == HAND else c.b for c in before.contacts if HAND in (c.a, c.b)}
        out.append(Step(before.keyframe, target, partners[0] if partners else None,
                        before.hand.closed and target in touched))  # fmt: skip
    return out


def contacts(clouds: dict[str, np.ndarray], distance: float) -> list[tuple[str, str]]:
    """The pairs of objects (names in order) whose clouds come within ``distance`` of each other: a plan's contact
    edges when it is built, a scene's contacts when it is matched to a keyframe."""
    names = [n for n in clouds if len(clouds[n])]
    trees = {n: cKDTree(clouds[n]) for n in names}
    pairs = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            nearest, _ = trees[b].query(clouds[a], distance_upper_bound=distance)
            if np.isfinite(nearest).any():
                pairs.append((a, b))
    return pairs


def matching_keyframe(graphs: list[ObjectGraph], observed: frozenset[frozenset[str]]) -> int | None:
    """The first keyframe whose contacts between objects are ``observed``; None when none is."""
    return next((g.keyframe for g in graphs if object_contacts(g) == observed), None)
