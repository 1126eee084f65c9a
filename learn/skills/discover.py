"""Skill discovery over a dataset (``reel discover``): segments, their skills, and the sidecars that keep them.

Per demonstration, the mid-level segments come from the temporal agglomeration (or, for
the baseline, from change points); all demonstrations' segments are then partitioned into
skills together, so a skill is the same across demonstrations. Adjacent segments of one
skill are one segment in the result. Each episode gets a sidecar
``<episode>.skills-<run id>.mcap`` (``schemas.skills``), its segments stamped with the
observations they begin at, on the episode's own timeline.

The run id is a hash of the discovery settings and of the episodes' contents, so another
dataset or another setting never overwrites a run, and the same ones give the same id.
Everything is seeded: the same data, settings and seed give byte-identical sidecars.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roboreel.schemas import skills

from ..data.cache import EpisodeCache, content_hash
from ..data.dataset import episode_index
from .agglomerate import agglomerate, mid_level
from .changepoint import changepoint_segments
from .config import DiscoverConfig, DiscoveryConfig
from .features import Demonstration, load_demonstrations
from .partition import partition, segment_features


@dataclass(frozen=True)
class Segmented:
    """One demonstration's discovered segments: (start, end) steps, end exclusive, and the skill of each."""

    demonstration: Demonstration
    bounds: list[tuple[int, int]]
    skills: list[int]

    def segments(self) -> list[skills.Segment]:
        """As sidecar segments: each from the observation its first step answered to the next segment's (the last
        to the demonstration's last step)."""
        stamps = self.demonstration.stamps
        return [skills.Segment(int(stamps[start]), int(stamps[min(end, len(stamps) - 1)]), skill, f"skill {skill}")
                for (start, end), skill in zip(self.bounds, self.skills, strict=True)]  # fmt: skip


@dataclass(frozen=True)
class Discovery:
    run_id: str
    demonstrations: list[Segmented]

    @property
    def skill_count(self) -> int:
        return len({skill for d in self.demonstrations for skill in d.skills})

    def write(self) -> list[Path]:
        """One sidecar per demonstration, beside its episode."""
        return [skills.write_segments(skills.sidecar_path(d.demonstration.path, self.run_id),
                                      d.demonstration.episode_id, d.segments())
                for d in self.demonstrations]  # fmt: skip


def run_id(config: DiscoveryConfig, paths: list[Path]) -> str:
    """The id of discovering with ``config`` over the episodes at ``paths`` (their contents, in name order)."""
    digest = hashlib.blake2b(config.key().encode(), digest_size=5)
    for path in sorted(paths, key=lambda p: p.name):
        digest.update(content_hash(path).encode())
    return digest.hexdigest()


def mid_level_segments(demonstration: Demonstration, config: DiscoveryConfig) -> list[tuple[int, int]]:
    """A demonstration's mid-level segments, by the configured segmenter; the walk aims at twice the skill cap."""
    aim = 2 * (config.skills or config.max_skills)
    if config.segmenter == "changepoint":
        return changepoint_segments(demonstration.features, aim, config.leaf)
    return mid_level(agglomerate(demonstration.features, config.leaf), config.min_length, aim)


def discover(
    config: DiscoverConfig,
    on_demonstration: Callable[[], None] | None = None,
    on_feature_step: Callable[[], None] | None = None,
) -> Discovery:
    """Discover the skills of the episodes ``config.data`` selects; ``on_demonstration()`` after each is
    segmented, ``on_feature_step()`` after each step of training the fusion model (progress)."""
    index = episode_index(config.data)
    episodes = [(Path(p), e) for p, e in zip(index["path"], index["episode_id"], strict=True)]
    episodes.sort(key=lambda pe: pe[0].name)
    settings = config.discovery
    cache = EpisodeCache(config.cache_dir)
    demonstrations = load_demonstrations(episodes, config.data, settings, cache, on_feature_step)
    cuts = []
    for demonstration in demonstrations:
        cuts.append(mid_level_segments(demonstration, settings))
        if on_demonstration is not None:
            on_demonstration()
    points = np.concatenate([segment_features(d.features, cut) for d, cut in zip(demonstrations, cuts, strict=True)])
    lengths = np.array([end - start for cut in cuts for start, end in cut], dtype=np.float64)
    labels = iter(partition(points, lengths, settings).tolist())
    segmented = [_joined(d, cut, [next(labels) for _ in cut]) for d, cut in zip(demonstrations, cuts, strict=True)]
    return Discovery(run_id(settings, [p for p, _ in episodes]), segmented)


def _joined(demonstration: Demonstration, cut: list[tuple[int, int]], labels: list[int]) -> Segmented:
    """The segments of ``cut`` with each run of one skill made one segment."""
    bounds: list[tuple[int, int]] = []
    kept: list[int] = []
    for (start, end), skill in zip(cut, labels, strict=True):
        if kept and kept[-1] == skill:
            bounds[-1] = (bounds[-1][0], end)
        else:
            bounds.append((start, end))
            kept.append(skill)
    return Segmented(demonstration, bounds, kept)
