"""The skill partition: the mid-level segments of every demonstration clustered into skills.

A segment is described by its first, middle and last step's features side by side (where
it starts, how it goes, where it ends), and the segments are clustered spectrally over an
RBF affinity (scikit-learn's ``SpectralClustering``, seeded, labels assigned by its
deterministic QR step). With a fixed number of skills that is the partition; with a cap,
the clusters whose segments are short on average (a few steps of a transition) are merged
into the nearest other cluster, one at a time, until none is short or one is left.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.distance import pdist
from sklearn.cluster import SpectralClustering

from .config import DiscoveryConfig


def segment_features(features: np.ndarray, segments: list[tuple[int, int]]) -> np.ndarray:
    """(segments, 3 x dims): each segment's first, middle and last step's features."""
    rows = [np.concatenate([features[start], features[(start + end - 1) // 2], features[end - 1]])
            for start, end in segments]  # fmt: skip
    return np.asarray(rows, dtype=np.float64)


def rbf_gamma(points: np.ndarray, gamma: float) -> float:
    """``gamma``, or when it is 0 the inverse of the median squared distance between the points (an affinity that
    neither vanishes nor saturates, whatever the features' scale)."""
    if gamma > 0:
        return gamma
    squared = pdist(points, "sqeuclidean")
    median = float(np.median(squared)) if len(squared) else 0.0
    return 1.0 / median if median > 0 else 1.0


def partition(points: np.ndarray, lengths: np.ndarray, config: DiscoveryConfig) -> np.ndarray:
    """A skill for each segment (``points``: their features, ``lengths``: their steps), numbered 0.. in order of
    first appearance."""
    k = min(config.skills or config.max_skills, len(points))
    if k <= 1:
        return np.zeros(len(points), dtype=np.int64)
    clustering = SpectralClustering(
        n_clusters=k,
        affinity="rbf",
        gamma=rbf_gamma(points, config.gamma),
        assign_labels="cluster_qr",
        random_state=config.seed,
    )
    with warnings.catch_warnings():  # a sparse affinity graph is an answer, not a fault, for a few segments
        warnings.filterwarnings("ignore", message="Graph is not fully connected")
        labels = clustering.fit_predict(points)
    if not config.skills:
        labels = merge_short(points, labels, lengths, config.short_skill)
    return first_seen_order(labels)


def merge_short(points: np.ndarray, labels: np.ndarray, lengths: np.ndarray, short: float) -> np.ndarray:
    """``labels`` with each cluster whose segments average fewer than ``short`` steps merged into the cluster whose
    centre is nearest its own, shortest first, until none is short or one cluster is left."""
    labels = labels.copy()
    while len(kept := np.unique(labels)) > 1:
        mean_length = {c: float(lengths[labels == c].mean()) for c in kept}
        shortest = min(kept, key=lambda c: (mean_length[c], c))
        if mean_length[shortest] >= short:
            break
        centre = points[labels == shortest].mean(axis=0)
        others = [c for c in kept if c != shortest]
        nearest = min(others, key=lambda c: (float(np.linalg.norm(points[labels == c].mean(axis=0) - centre)), c))
        labels[labels == shortest] = nearest
    return labels


def first_seen_order(labels: np.ndarray) -> np.ndarray:
    """``labels`` renumbered 0, 1, ... in the order they first occur."""
    _, first = np.unique(labels, return_index=True)
    order = np.argsort(np.argsort(first))
    return order[np.searchsorted(np.unique(labels), labels)]
