"""The changepoint baseline's segments: ruptures' kernel change-point detection in place of the agglomeration.

``ruptures.KernelCPD`` with an RBF kernel finds the change points that best split a
demonstration's features into a given number of segments, each at least a leaf long; the
baseline asks for as many segments as the agglomeration's walk aims at, and the skill
partition then proceeds as BUDS's does.
"""

from __future__ import annotations

import numpy as np
import ruptures


def changepoint_segments(features: np.ndarray, segments: int, min_size: int) -> list[tuple[int, int]]:
    """(start, end) steps of up to ``segments`` segments of ``features``, each at least ``min_size`` steps."""
    steps = len(features)
    most = max(1, min(segments, steps // max(min_size, 1)))
    if most <= 1:
        return [(0, steps)]
    ends = ruptures.KernelCPD(kernel="rbf", min_size=min_size).fit(features).predict(n_bkps=most - 1)
    starts = [0, *ends[:-1]]
    return [(int(a), int(b)) for a, b in zip(starts, ends, strict=True)]
