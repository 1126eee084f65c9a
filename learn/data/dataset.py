"""Training samples from cached episodes: windows of observations and the actions that follow them.

A sample at control step ``t`` holds the observations of steps ``t - history + 1 .. t`` and
the actions of steps ``t .. t + horizon - 1``; windows reaching past an episode's ends
repeat its first observation or last action (robomimic's padding). Episodes are split into
train and validation whole, so no episode is in both. Low-dimensional observations and
actions are standardised by statistics of the training episodes, kept with the checkpoint.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl
import torch
from torch.utils.data import Dataset

from roboreel.replay.index import scan

from .align import DatasetError
from .cache import EpisodeCache
from .spec import DatasetSpec

#: Standard deviations below this are treated as this (a constant dimension is not blown up).
STD_FLOOR = 1e-6


@dataclass
class KeyStats:
    mean: np.ndarray
    std: np.ndarray
    min: np.ndarray
    max: np.ndarray


class Stats(dict[str, KeyStats]):
    """Per key (``obs/<key>``, ``action``): mean, std, min, max over the training episodes."""

    @classmethod
    def of(cls, episodes: list[dict[str, np.ndarray]]) -> Stats:
        stats = cls()
        for key in (k for k in episodes[0] if k == "action" or k.startswith("obs/")):
            rows = np.concatenate([np.asarray(e[key], dtype=np.float64) for e in episodes])
            stats[key] = KeyStats(rows.mean(0), np.maximum(rows.std(0), STD_FLOOR), rows.min(0), rows.max(0))
        return stats

    def to_json(self) -> str:
        return json.dumps(
            {k: {f: getattr(s, f).tolist() for f in ("mean", "std", "min", "max")} for k, s in self.items()}
        )

    @classmethod
    def from_json(cls, text: str) -> Stats:
        return cls(
            {
                k: KeyStats(*(np.asarray(v[f]) for f in ("mean", "std", "min", "max")))
                for k, v in json.loads(text).items()
            }
        )

    def normalize(self, key: str, values: np.ndarray) -> np.ndarray:
        """Observations to zero mean and unit deviation; actions to [-1, 1] by their range (robomimic's), which a
        policy's tanh-squashed output covers."""
        s = self[key]
        if key == "action":
            half = np.maximum((s.max - s.min) / 2, STD_FLOOR)
            return ((values - (s.max + s.min) / 2) / half).astype(np.float32)
        return ((values - s.mean) / s.std).astype(np.float32)

    def denormalize(self, key: str, values: np.ndarray) -> np.ndarray:
        s = self[key]
        if key == "action":
            return values * np.maximum((s.max - s.min) / 2, STD_FLOOR) + (s.max + s.min) / 2
        return values * s.std + s.mean


class EpisodeDataset(Dataset):
    def __init__(self, episodes: list[dict[str, np.ndarray]], spec: DatasetSpec, stats: Stats) -> None:
        self.episodes, self.spec, self.stats = episodes, spec, stats
        self.index = [(e, t) for e, episode in enumerate(episodes) for t in range(len(episode["action"]))]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        e, t = self.index[i]
        episode = self.episodes[e]
        n = len(episode["action"])
        past = np.clip(np.arange(t - self.spec.history + 1, t + 1), 0, n - 1)
        future = np.clip(np.arange(t, t + self.spec.horizon), 0, n - 1)
        sample = {"action": torch.from_numpy(self.stats.normalize("action", episode["action"][future]))}
        for key, array in episode.items():
            if key.startswith("obs/"):
                sample[key] = torch.from_numpy(self.stats.normalize(key, array[past]))
            elif key.startswith("image/"):  # (history, 3, H, W) uint8; augmentation and scaling happen on batches
                sample[key] = torch.from_numpy(np.ascontiguousarray(array[past].transpose(0, 3, 1, 2)))
        return sample


def episode_paths(spec: DatasetSpec) -> list[Path]:
    """The closed, readable episodes of the spec's directory that its ``where`` selects, in name order."""
    directory = Path(spec.episodes)
    if not directory.is_dir():
        raise DatasetError(f"dataset directory {directory} does not exist")
    index = scan(directory).filter(pl.col("status") == "ok")
    if spec.where:
        try:
            index = index.sql(f"SELECT * FROM self WHERE {spec.where}")
        except Exception as exc:  # polars names the column or the syntax
            raise DatasetError(f"where {spec.where!r} does not apply to the index of {directory}: {exc}") from exc
    paths = sorted(Path(p) for p in index["path"])
    if not paths:
        raise DatasetError(f"no episode of {directory} matches {spec.where!r} (see `reel ls {directory}`)")
    return paths


def split_episodes(paths: list[Path], spec: DatasetSpec) -> tuple[list[Path], list[Path]]:
    order = np.random.default_rng(spec.seed).permutation(len(paths))
    n_val = min(len(paths) - 1, round(spec.val_fraction * len(paths))) if spec.val_fraction else 0
    if spec.val_fraction and n_val == 0 and len(paths) > 1:
        n_val = 1
    val = sorted(paths[i] for i in order[:n_val])
    return sorted(set(paths) - set(val)), val


def build_datasets(spec: DatasetSpec, cache_dir: str | Path) -> tuple[EpisodeDataset, EpisodeDataset, Stats]:
    """Train and validation datasets, and the training statistics, from the cache (decoding what is new)."""
    cache = EpisodeCache(cache_dir)
    train_paths, val_paths = split_episodes(episode_paths(spec), spec)
    train = [cache.load(p, spec) for p in train_paths]
    val = [cache.load(p, spec) for p in val_paths]
    stats = Stats.of(train)
    return EpisodeDataset(train, spec, stats), EpisodeDataset(val, spec, stats), stats
