"""LOTUS's skill library: the segments of every stage's demonstrations, each in a skill, grown stage by stage.

A segment is described by its steps' features pooled (the mean), and segments are compared by
cosine similarity. The base stage clusters its segments spectrally (the affinity: cosine
similarity mapped to [0, 1]), with K0 the number of skills whose partition has the best
silhouette (cosine) over a sweep. In a later stage each new segment is scored against the
library as it stands: the silhouette it would have in its nearest skill, (b - a) / max(a, b),
with a its mean cosine distance to that skill's segments and b to the next nearest skill's.
Above ``threshold`` it joins that skill (whose policy is then fine-tuned on its new data and
its buffer); below, it is new behaviour. The stage's new-behaviour segments are partitioned
among themselves as the base stage's are, and each part starts a skill of its own; each part
must hold as many segments as half the stage's demonstrations (a behaviour of the task is one
most of its demonstrations show), and a partition whose silhouette is not above ``threshold``
either is one new behaviour, one new skill. (Scored
one by one instead, each against the skills the segments before it had started, a new task's
first demonstration started a skill for nearly each of its segments: eight new skills of six to
34 segments for suite_goal's cube on the stove, where the base stage's skills hold whole phases
of tasks, and none of them learned.) Skills that got no new segment are left untouched.

The library is a JSON file (each demonstration's segment bounds and skills, each skill's origin
and how many skills each stage ended with), written whole after a stage: a resumed run reads it back as it was.
The features are computed again at each stage over every demonstration seen so far, so they
are scaled alike; the segments and their skills, once given, do not change.
"""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from sklearn.cluster import SpectralClustering
from sklearn.metrics import silhouette_score
from sklearn.metrics.pairwise import cosine_distances


@dataclass(frozen=True)
class LibrarySettings:
    max_new: int = 8  # K0's sweep is 2..max_new in the base stage; at most as many new skills in a later one
    threshold: float = 0.2  # a new segment's silhouette above this joins its nearest skill
    seed: int = 0


def pooled(features: np.ndarray, bounds: list[tuple[int, int]]) -> np.ndarray:
    """(segments, dims): each segment's steps' features, averaged."""
    return np.asarray([features[a:b].mean(axis=0) for a, b in bounds], dtype=np.float64)


def cluster(points: np.ndarray, most: int, seed: int, floor: float = -np.inf, smallest: int = 1) -> np.ndarray:
    """Labels 0.. of ``points`` by spectral clustering on cosine affinity, the number of clusters (2..``most``)
    with the best silhouette among the partitions whose every cluster holds ``smallest`` points; one cluster when
    there are too few points to compare partitions, or when the best partition's silhouette is not above
    ``floor`` (the points are one behaviour)."""
    if len(points) < 3 or most < 2:
        return np.zeros(len(points), dtype=np.int64)
    affinity = np.clip(1.0 - cosine_distances(points) / 2.0, 0.0, 1.0)  # cosine similarity, mapped to [0, 1]
    best, best_score = np.zeros(len(points), dtype=np.int64), -np.inf
    for k in range(2, min(most, len(points) - 1) + 1):
        clustering = SpectralClustering(n_clusters=k, affinity="precomputed", assign_labels="cluster_qr",
                                        random_state=seed)  # fmt: skip
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Graph is not fully connected")
            labels = clustering.fit_predict(affinity)
        if len(np.unique(labels)) < 2 or np.bincount(labels).min() < smallest:
            continue
        score = silhouette_score(points, labels, metric="cosine")
        if score > best_score:  # ties keep the fewer skills
            best, best_score = labels, score
    if best_score <= floor:
        return np.zeros(len(points), dtype=np.int64)
    _, order = np.unique(best, return_inverse=True)
    return order.astype(np.int64)


def silhouettes(new: np.ndarray, members: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each new segment: its nearest skill (by mean cosine distance to the skill's segments) and the
    silhouette it would have there, against the next nearest skill (1 when the library has one skill)."""
    skills = np.unique(labels)
    distance = cosine_distances(new, members)
    mean = np.stack([distance[:, labels == k].mean(axis=1) for k in skills], axis=1)  # (new, skills)
    order = np.argsort(mean, axis=1, kind="stable")
    a = mean[np.arange(len(new)), order[:, 0]]
    if len(skills) == 1:
        return skills[order[:, 0]], np.ones(len(new))
    b = mean[np.arange(len(new)), order[:, 1]]
    return skills[order[:, 0]], (b - a) / np.maximum(np.maximum(a, b), 1e-12)


@dataclass
class SkillLibrary:
    #: per demonstration (episode id): its segments' (start, end) steps and the skill of each
    segments: dict[str, list[tuple[int, int]]] = field(default_factory=dict)
    skills: dict[str, list[int]] = field(default_factory=dict)
    sizes: list[int] = field(default_factory=list)  # how many skills the library had after each stage
    #: per skill: the trained skill its policy started from (a base stage's skill: itself)
    origins: list[int] = field(default_factory=list)

    @property
    def size(self) -> int:
        return self.sizes[-1] if self.sizes else 0

    def add_stage(
        self,
        features: dict[str, np.ndarray],
        bounds: dict[str, list[tuple[int, int]]],
        settings: LibrarySettings,
        frozen: bool = False,
    ) -> set[int]:
        """Put the new demonstrations' segments (``bounds``, per episode id) into skills; ``features`` holds every
        demonstration's per-step features, old and new. Returns the skills that got new segments. ``frozen``:
        the library grows no skill after the base stage (every segment joins its nearest)."""
        new_ids = [e for e in bounds if e not in self.segments]
        points = np.concatenate([pooled(features[e], bounds[e]) for e in new_ids])
        if not self.sizes:  # the base stage
            labels = cluster(points, settings.max_new, settings.seed)
            size = int(labels.max()) + 1
            self.origins = list(range(size))
        else:
            old_ids = list(self.segments)
            members = np.concatenate([pooled(features[e], self.segments[e]) for e in old_ids])
            old_labels = np.concatenate([self.skills[e] for e in old_ids])
            labels, score = silhouettes(points, members, old_labels)
            fresh = np.flatnonzero(np.zeros(len(points), bool) if frozen else score <= settings.threshold)
            size = self.size
            if len(fresh):
                # a behaviour of the task is one most of its demonstrations show: a part of fewer segments is not
                half = -(-len(new_ids) // 2)
                parts = cluster(points[fresh], settings.max_new, settings.seed, settings.threshold, smallest=half)
                for part in range(int(parts.max()) + 1):  # its policy starts as its segments' most common nearest's
                    nearest = np.bincount(labels[fresh[parts == part]]).argmax()
                    self.origins.append(self.origins[nearest])
                labels[fresh] = size + parts
                size += int(parts.max()) + 1
        start = 0
        for e in new_ids:
            n = len(bounds[e])
            self.segments[e] = [(int(a), int(b)) for a, b in bounds[e]]
            self.skills[e] = [int(k) for k in labels[start : start + n]]
            start += n
        self.sizes.append(size)
        return {int(k) for k in labels}

    def save(self, path: Path) -> None:
        data = {"sizes": self.sizes, "segments": self.segments, "skills": self.skills, "origins": self.origins}
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> SkillLibrary:
        data = json.loads(path.read_text())
        segments = {e: [tuple(b) for b in bounds] for e, bounds in data["segments"].items()}
        # a library saved before skills had origins: each started from nothing, its own
        return cls(segments, data["skills"], data["sizes"], data.get("origins", list(range(data["sizes"][-1]))))
