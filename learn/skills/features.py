"""Per-step features of demonstrations, what discovery segments and clusters.

The low-dimensional backend (the default) reads the observation keys the discovery config
names through the decoded-episode cache (the one training uses), side by side per step,
each key centred and scaled to unit spread over all the demonstrations: L2 distances would
otherwise be the metres of the objects' positions and ignore the gripper.

Besides the observations it may name features derived from them (``DERIVED``). The default,
``objects_near``, is each object's distance from the hand on a log scale, log(d + near): a
step of a skill is about the object the hand is at, and a log makes centimetres near it
count as much as decimetres far off, where positions would weigh most the objects the hand
is far from. On 98 kitchen demonstrations the expert's phases are matched at ARI 0.65 with
the gripper and ``objects_near``, against 0.50 with the gripper, hand position and
``objects_rel`` (``experiments/results/buds_kitchen.md``).
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..data.align import DatasetError
from ..data.cache import EpisodeCache
from ..data.spec import DatasetSpec
from .config import DiscoveryConfig
from .derived import DERIVED


def _reads(key: str) -> str:
    """The observation key a feature is read from."""
    return DERIVED[key][0] if key in DERIVED else key


def _feature(key: str, arrays: dict, config: DiscoveryConfig) -> np.ndarray:
    rows = np.asarray(arrays[f"obs/{_reads(key)}"], dtype=np.float64)
    return DERIVED[key][1](rows, config) if key in DERIVED else rows


@dataclass(frozen=True)
class Demonstration:
    """One episode as discovery sees it: its steps' features and observation stamps."""

    path: Path
    episode_id: str
    features: np.ndarray  # (steps, dims), each key centred and scaled
    stamps: np.ndarray  # (steps,) ns: the observation each step answered


def load_demonstrations(
    episodes: list[tuple[Path, str]], spec: DatasetSpec, config: DiscoveryConfig, cache: EpisodeCache
) -> list[Demonstration]:
    """The ``(path, episode id)`` episodes as demonstrations, in the order given."""
    reads = tuple(dict.fromkeys(_reads(key) for key in config.obs_keys))
    spec = dataclasses.replace(spec, obs_keys=reads, cameras=(), history=1, horizon=1)
    raw = []
    for path, episode_id in episodes:
        arrays = cache.load(path, spec)
        blocks = [_feature(key, arrays, config) for key in config.obs_keys]
        rows = np.concatenate(blocks, axis=1)
        widths = [b.shape[1] for b in blocks]
        if len(rows) < 2:
            raise DatasetError(f"{path}: {len(rows)} control step(s); a demonstration to segment needs more")
        if raw and rows.shape[1] != raw[0][2].shape[1]:
            raise DatasetError(
                f"{path}: {rows.shape[1]} feature values a step, {raw[0][0]} has {raw[0][2].shape[1]} (another "
                f"task's objects?); discover skills over demonstrations of one scene, or leave objects_rel out"
            )
        raw.append((path, episode_id, rows, np.asarray(arrays["stamps"], dtype=np.int64)))
    stacked = np.concatenate([rows for _, _, rows, _ in raw])
    edges = np.cumsum([0, *widths])
    # One scale per key (the root mean variance of its values), not per value: a value that barely moves (the
    # hand's orientation while it points down) would otherwise be blown up to the size of the hand's travel.
    scale = np.concatenate([np.full(b - a, max(float(np.sqrt(stacked[:, a:b].var(axis=0).mean())), 1e-9))
                            for a, b in itertools.pairwise(edges)])  # fmt: skip
    mean = stacked.mean(axis=0)
    return [Demonstration(path, episode_id, (rows - mean) / scale, stamps) for path, episode_id, rows, stamps in raw]
