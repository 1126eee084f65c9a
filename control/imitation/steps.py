"""What a plan asks the robot to do, step by step: which object to move, relative to which, from which keyframe.

Between two keyframes of an ORION plan one object moves the most: the target, taken by the
distance its cloud's centre travels. The reference is the object whose contacts with the target
change between the two keyframes (the plate the cube comes to rest on); without one, the step
moves the target in the table's frame. A step is done with the grip the hand had at its start
keyframe (closed: the target is carried). Executing, the robot's current scene is matched to a
keyframe by its contacts between objects, the hand left out: the first keyframe whose contact set
is the observed one is where the plan goes on from (a scene matching none says so).

One motion can span several keyframes: the velocity statistics change where the hand lifts an
object and again where it carries it across. A target that touches nothing at the keyframe
between two of its moves is in the air, held: the two are one step (letting go there would drop
it), which runs from the first move's keyframe to the last's end.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, Delaunay, QhullError, cKDTree

from roboreel.schemas import codec
from roboreel.schemas.messages import ObjectGraph

HAND = "hand"
#: m: an object whose cloud's centre moves less than this between two keyframes has not moved (tracking noise, the
#: hand brushing it)
MOVED = 0.02
#: m: an object whose lowest point is this near the table (z = 0 in a plan) lies on it
TABLE = 0.02


@dataclass(frozen=True)
class Step:
    keyframe: int  # the step runs from this keyframe
    target: str  # the object moved
    reference: str | None  # the object the target's motion is relative to (None: the table)
    carried: bool  # the hand's grip is closed over the target: it is grasped and carried
    end: int = -1  # to this keyframe (-1: the next one)

    @property
    def last(self) -> int:
        return self.keyframe + 1 if self.end < 0 else self.end


def object_contacts(graph: ObjectGraph) -> frozenset[frozenset[str]]:
    """The graph's contacts between objects (the hand's left out), unordered pairs."""
    return frozenset(frozenset((c.a, c.b)) for c in graph.contacts if HAND not in (c.a, c.b))


def centres(graph: ObjectGraph) -> dict[str, np.ndarray]:
    return {o.name: codec.array(o.points).mean(axis=0) for o in graph.objects if len(codec.array(o.points))}


def hand_touched(graph: ObjectGraph) -> set[str]:
    """The objects the hand touches at this keyframe."""
    return {c.a if c.b == HAND else c.b for c in graph.contacts if HAND in (c.a, c.b)}


def _target(before: ObjectGraph, after: ObjectGraph) -> str | None:
    """The object that moves the most between two keyframes, when one moves at all: of those the hand touches at
    either keyframe, when it touches any. A basket the hand has just dropped a box into seems to move (the hand
    hid part of it, the box fell in: its visible points' centre shifts) while the box, let go, stays put."""
    start, end = centres(before), centres(after)
    moved = {n: float(np.linalg.norm(end[n] - start[n])) for n in start if n in end}
    touched = hand_touched(before) | hand_touched(after)
    pool = {n: d for n, d in moved.items() if n in touched} or moved
    target = max(pool, key=pool.get) if pool else None
    return target if target is not None and pool[target] >= MOVED else None


def steps(graphs: list[ObjectGraph]) -> list[Step]:
    """A step for each stretch of keyframes over which one object moves (held in the air between them)."""
    moves = [(k, _target(before, after)) for k, (before, after) in enumerate(itertools.pairwise(graphs))]
    spans: list[tuple[int, int, str]] = []  # first keyframe, last keyframe, target
    for k, target in moves:
        if target is None:
            continue
        if spans and spans[-1][1] == k and spans[-1][2] == target and not _rests(graphs[k], target):
            spans[-1] = (spans[-1][0], k + 1, target)
        else:
            spans.append((k, k + 1, target))
    out = []
    for first, last, target in spans:
        before, after = graphs[first], graphs[last]
        changed = object_contacts(before) ^ object_contacts(after)
        partners = sorted(n for pair in changed if target in pair for n in pair if n != target)
        carried = before.hand.closed and target in hand_touched(before)
        out.append(Step(before.keyframe, target, partners[0] if partners else None, carried,
                        -1 if last == first + 1 else last))  # fmt: skip
    return out


def cloud_of(graph: ObjectGraph, name: str) -> np.ndarray:
    node = next((o for o in graph.objects if o.name == name), None)
    return np.zeros((0, 3)) if node is None else codec.array(node.points).astype(np.float64)


def _rests(graph: ObjectGraph, target: str) -> bool:
    """Whether ``target`` touches another object at this keyframe (or lies on the table: its lowest point on it)."""
    if any(target in pair for pair in object_contacts(graph)):
        return True
    cloud = cloud_of(graph, target)
    return len(cloud) > 0 and float(cloud[:, 2].min()) < TABLE


def _inside(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether cloud ``a`` stands in ``b``: its centre over ``b``'s footprint (the convex hull of its points seen
    from above) and its lowest point between ``b``'s lowest and its top (a basket does not stand in the cube held
    over it). A container's wall hides what is in it from a camera low beside it, so the two clouds can stay
    apart by more than a contact's distance."""
    if len(b) < 3 or not float(b[:, 2].min()) <= float(a[:, 2].min()) < float(b[:, 2].max()):
        return False
    try:
        footprint = Delaunay(b[ConvexHull(b[:, :2]).vertices, :2])
    except QhullError:  # a footprint seen edge-on: a line, no area to stand in
        return False
    return bool(footprint.find_simplex(a[:, :2].mean(axis=0)) >= 0)


def contacts(clouds: dict[str, np.ndarray], distance: float) -> list[tuple[str, str]]:
    """The pairs of objects (names in order) that touch: their clouds come within ``distance`` of each other, or
    one stands in the other (a cube in a basket whose wall hides the cube's bottom). A plan's contact edges when it
    is built, a scene's contacts when it is matched to a keyframe; both clouds z-up over the table."""
    names = [n for n in clouds if len(clouds[n])]
    trees = {n: cKDTree(clouds[n]) for n in names}
    pairs = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            nearest, _ = trees[b].query(clouds[a], distance_upper_bound=distance)
            if np.isfinite(nearest).any() or _inside(clouds[a], clouds[b]) or _inside(clouds[b], clouds[a]):
                pairs.append((a, b))
    return pairs


def matching_keyframe(
    graphs: list[ObjectGraph], observed: frozenset[frozenset[str]], among: frozenset[str] | None = None
) -> int | None:
    """The first keyframe whose contacts between objects are ``observed``; None when none is. With ``among``
    (the objects the plan moves or moves onto), only their contacts with each other count: where the other objects
    of a new layout happen to stand (a box beside the milk in the video, apart from it now) does not stop the
    plan."""

    def kept(pairs: frozenset[frozenset[str]]) -> frozenset[frozenset[str]]:
        return pairs if among is None else frozenset(p for p in pairs if p <= among)

    return next((g.keyframe for g in graphs if kept(object_contacts(g)) == kept(observed)), None)
