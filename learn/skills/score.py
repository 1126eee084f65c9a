"""Segmentation against the scripted expert's phases: the adjusted Rand index of the two, per demonstration.

Each step is labelled with the segment it falls in (a segment spans its start stamp up to
the next one's), once by the discovered segments and once by the expert's phases
(``<episode>.skills-expert.mcap``); scikit-learn's ``adjusted_rand_score`` of the two
labellings is 1 when the boundaries agree, about 0 for boundaries placed at random.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.metrics import adjusted_rand_score

from roboreel.schemas import skills

from .discover import Discovery


def step_labels(segments: list[skills.Segment], stamps: np.ndarray) -> np.ndarray:
    """The index of the segment each stamp falls in (before the first: the first)."""
    starts = np.array([s.start_ns for s in segments], dtype=np.int64)
    return np.clip(np.searchsorted(starts, stamps, side="right") - 1, 0, None)


@dataclass(frozen=True)
class Agreement:
    """The adjusted Rand index of each demonstration that has the expert's phases beside it."""

    scores: dict[str, float]  # episode id -> ARI
    without_phases: int  # demonstrations with no expert sidecar (not scored)

    @property
    def mean(self) -> float:
        return float(np.mean(list(self.scores.values()))) if self.scores else float("nan")

    @property
    def std(self) -> float:
        return float(np.std(list(self.scores.values()))) if self.scores else float("nan")


def against_expert(discovery: Discovery) -> Agreement:
    scores, missing = {}, 0
    for segmented in discovery.demonstrations:
        demonstration = segmented.demonstration
        expert = skills.sidecar_path(demonstration.path, skills.EXPERT)
        if not expert.exists():
            missing += 1
            continue
        truth = step_labels(skills.read_segments(expert), demonstration.stamps)
        found = step_labels(segmented.segments(), demonstration.stamps)
        scores[demonstration.episode_id] = float(adjusted_rand_score(truth, found))
    return Agreement(scores, missing)
