"""Per-step features of demonstrations, what discovery segments and clusters.

The low-dimensional backend (the default) reads the observation keys the discovery config
names through the decoded-episode cache (the one training uses), side by side per step,
each key centred and scaled to unit spread over all the demonstrations: L2 distances would
otherwise be the metres of the objects' positions and ignore the gripper.

Besides the observations it may name features derived from them (``DERIVED``). The default,
``objects_near``, is each object's distance from the hand on a log scale, log(d + near): a
step of a skill is about the object the hand is at, and a log makes centimetres near it
count as much as decimetres far off, where positions would weigh most the objects the hand
is far from. With the gripper and the articulations (the stove's knob), 99 DART-perturbed
kitchen demonstrations match the expert's phases at ARI 0.79; without the knob 0.61, and
with the hand position and ``objects_rel`` in place of the distances 0.49
(``experiments/results/buds_kitchen.md``).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..data.align import DatasetError
from ..data.cache import EpisodeCache
from ..data.spec import DatasetSpec
from .config import DiscoveryConfig
from .derived import DERIVED
from .frames import frame_steps, held, rendered_frames
from .fusion import fusion_features
from .pretrained import pretrained_features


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
    episodes: list[tuple[Path, str]],
    spec: DatasetSpec,
    config: DiscoveryConfig,
    cache: EpisodeCache,
    on_step: Callable[[], None] | None = None,
) -> list[Demonstration]:
    """The ``(path, episode id)`` episodes as demonstrations, in the order given; ``on_step()`` after each step of
    training the fusion model (progress)."""
    keys = config.obs_keys if config.features == "lowdim" else config.proprio_keys
    reads = tuple(dict.fromkeys(_reads(key) for key in keys))
    spec = dataclasses.replace(spec, obs_keys=reads, cameras=(), history=1, horizon=1)
    raw = []
    for path, episode_id in episodes:
        arrays = cache.load(path, spec)
        blocks = [_feature(key, arrays, config) for key in keys]
        steps = len(blocks[0])
        if steps < 2:
            raise DatasetError(f"{path}: {steps} control step(s); a demonstration to segment needs more")
        if raw and [b.shape[1] for b in blocks] != [b.shape[1] for b in raw[0][2]]:
            raise DatasetError(
                f"{path}: {sum(b.shape[1] for b in blocks)} feature values a step, {raw[0][0]} has "
                f"{sum(b.shape[1] for b in raw[0][2])} (another task's objects?); discover skills over "
                "demonstrations of one scene"
            )
        raw.append((path, episode_id, blocks, np.asarray(arrays["stamps"], dtype=np.int64)))
    per_key = [_standardised([blocks[k] for _, _, blocks, _ in raw]) for k in range(len(keys))]
    blocks = [list(demo) for demo in zip(*per_key, strict=True)]
    if config.features != "lowdim":
        seen = image_features([(path, stamps) for path, _, _, stamps in raw], blocks, config, cache.directory, on_step)
        blocks = [[image] if config.features == "fusion" else [image, *rest]
                  for image, rest in zip(_standardised(seen), blocks, strict=True)]  # fmt: skip
    return [Demonstration(path, episode_id, np.concatenate(demo, axis=1), stamps)
            for (path, episode_id, _, stamps), demo in zip(raw, blocks, strict=True)]  # fmt: skip


def _standardised(rows: list[np.ndarray]) -> list[np.ndarray]:
    """One feature's rows of every demonstration, centred over all of them and scaled by one number, the root mean
    variance of its values, not one per value: a value that barely moves (the hand's orientation while it points
    down) would otherwise be blown up to the size of the hand's travel."""
    stacked = np.concatenate(rows)
    mean, scale = stacked.mean(axis=0), max(float(np.sqrt(stacked.var(axis=0).mean())), 1e-9)
    return [(r - mean) / scale for r in rows]


def image_features(
    demonstrations: list[tuple[Path, np.ndarray]],
    proprio: list[list[np.ndarray]],
    config: DiscoveryConfig,
    cache: Path,
    on_step: Callable[[], None] | None = None,
) -> list[np.ndarray]:
    """Per demonstration (path, observation stamps), each step's image features (steps, D): the fusion model's
    latent (trained here on every demonstration's frames and ``proprio``, the normalised proprioception blocks) or
    the pretrained encoder's embedding, of the frame rendered at or before the step."""
    frames = [rendered_frames(path, stamps, config.cameras, config.image_size, config.frame_stride, cache)
              for path, stamps in demonstrations]  # fmt: skip
    counts = [len(next(iter(f.values()))) for f in frames]
    together = {c: np.concatenate([f[c] for f in frames]) for c in config.cameras}
    if config.features == "fusion":
        rendered = [np.concatenate(blocks, axis=1)[frame_steps(len(blocks[0]), config.frame_stride)]
                    for blocks in proprio]  # fmt: skip
        values = fusion_features(together, np.concatenate(rendered), config, on_step)
    else:
        values = pretrained_features(together, config.encoder)
    edges = np.cumsum([0, *counts])
    return [held(values[a:b], len(stamps), config.frame_stride)
            for (a, b), (_, stamps) in zip(itertools.pairwise(edges), demonstrations, strict=True)]  # fmt: skip
