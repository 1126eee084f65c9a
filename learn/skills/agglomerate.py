"""Temporal agglomeration of one demonstration into a tree of segments, and the mid-level segments cut from it.

BUDS (the dissertation's skill discovery) clusters a demonstration bottom-up in time: the
steps are grouped into leaves of a few steps, and the two *adjacent* segments most alike
(their mean features nearest in L2) are merged, again and again, until one segment is left.
Merging only neighbours keeps every node a stretch of time, so the tree's cuts are
segmentations. The mid-level segments are a cut: walk the tree breadth-first from the root,
splitting every segment longer than the minimum length, until there are about twice as
many segments as skills sought.

Where we differ: the L2 distance of two segments' means is weighted as Ward's criterion
weighs it, by sqrt(n_a n_b / (n_a + n_b)) for segments of n_a and n_b steps (the rise in
the squared error that merging them costs). Unweighted, a long segment's mean is near every
short neighbour's, so the tree grows as a chain that swallows one leaf at a time and leaves
the odd few steps at a demonstration's ends for last: its breadth-first cut then spends its
budget splitting those, and on 19 kitchen demonstrations the expert's phases were matched
at an adjusted Rand index of 0.35; weighted, the tree is balanced and they are matched at
0.53 (``experiments/results/buds_kitchen.md``). It is the criterion scikit-learn's
``AgglomerativeClustering(linkage="ward")`` uses, restricted to neighbours by a chain
connectivity, which ``benchmarks/skills.py`` times this against.

Each merge looks at one pair's distance and recomputes two, so a demonstration of n leaves
costs O(n^2) comparisons done as O(n) NumPy calls. The walk is bounded by the number of
nodes: it never loops (the reference code's walk had no bound).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tree:
    """The merge tree of a demonstration: nodes ``0 .. leaves-1`` are the leaves, node ``leaves + i`` is the
    ``i``-th merge of ``children[i]``; each node spans steps ``starts[node] .. ends[node]`` (end exclusive)."""

    starts: np.ndarray
    ends: np.ndarray
    children: np.ndarray  # (merges, 2): the nodes each merge joined, earlier in time first
    leaves: int

    @property
    def root(self) -> int:
        return len(self.starts) - 1

    def length(self, node: int) -> int:
        return int(self.ends[node] - self.starts[node])


def leaf_bounds(steps: int, leaf: int) -> np.ndarray:
    """Where the leaves of ``leaf`` steps start (and, last, where the demonstration ends); a short remainder joins
    the last leaf, so that no leaf is shorter than ``leaf`` (unless the whole demonstration is)."""
    starts = list(range(0, max(steps - leaf, 0) + 1, leaf)) or [0]
    return np.array([*starts, steps], dtype=np.int64)


def agglomerate(features: np.ndarray, leaf: int) -> Tree:
    """The merge tree of one demonstration's per-step ``features`` (steps x dims): adjacent segments merged in
    order of their Ward-weighted distance, nearest first."""
    features = np.asarray(features, dtype=np.float64)
    bounds = leaf_bounds(len(features), leaf)
    n = len(bounds) - 1
    counts = np.diff(bounds).astype(np.float64)
    means = np.add.reduceat(features, bounds[:-1], axis=0) / counts[:, None]
    # Per live segment (indexed by its first leaf): its tree node, its neighbours' first leaves (n, -1: none) and
    # its distance to the next one. Plain lists: each merge touches a few entries, where NumPy's per-call cost
    # would be most of the time; only the search for the nearest pair is one NumPy call.
    node, size = list(range(n)), counts.tolist()
    following, preceding = list(range(1, n + 1)), list(range(-1, n - 1))
    gap = np.full(n, np.inf)
    weights = np.sqrt(counts[1:] * counts[:-1] / (counts[1:] + counts[:-1]))
    gap[:-1] = weights * np.linalg.norm(means[1:] - means[:-1], axis=1)

    def distance(i: int, j: int) -> float:
        diff = means[i] - means[j]
        return math.sqrt(size[i] * size[j] / (size[i] + size[j]) * float(diff @ diff))

    starts, ends = bounds[:-1].tolist(), bounds[1:].tolist()
    children = np.empty((n - 1, 2), dtype=np.int64)
    for merge in range(n - 1):
        i = int(np.argmin(gap))  # ties: the earliest pair, so the tree is the same on every run
        j = following[i]
        children[merge] = node[i], node[j]
        starts.append(starts[node[i]])
        ends.append(ends[node[j]])
        node[i] = n + merge
        total = size[i] + size[j]
        means[i] = (means[i] * size[i] + means[j] * size[j]) / total
        size[i] = total
        after = following[i] = following[j]
        gap[j] = np.inf
        if after < n:
            preceding[after] = i
            gap[i] = distance(i, after)
        else:
            gap[i] = np.inf
        if preceding[i] >= 0:
            gap[preceding[i]] = distance(preceding[i], i)
    return Tree(np.array(starts, dtype=np.int64), np.array(ends, dtype=np.int64), children, n)


def mid_level(tree: Tree, min_length: int, segments: int) -> list[tuple[int, int]]:
    """The cut of ``tree`` that a breadth-first walk from the root reaches: each segment longer than ``min_length``
    is split into its two children, in order of depth, until there are ``segments`` of them or none can be split.
    The segments as (start, end) steps, in time order."""
    cut = {tree.root}
    queue = deque([tree.root])
    while queue and len(cut) < segments:
        node = queue.popleft()
        if node < tree.leaves or tree.length(node) <= min_length:
            continue
        left, right = tree.children[node - tree.leaves]
        cut.remove(node)
        cut.update((int(left), int(right)))
        queue.extend((int(left), int(right)))
    return sorted((int(tree.starts[node]), int(tree.ends[node])) for node in cut)
