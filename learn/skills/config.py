"""How skills are discovered: the ``discovery:`` section of a config such as ``learn/configs/buds_kitchen.yaml``.

Every value is typed and range-checked like a training setting (``learn.settings``), so
``--set discovery.leaf=0`` is a one-line error. The defaults are the dissertation's for
its Kitchen task: leaves of 10 steps, segments of at least 35, at most 8 skills.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from ..data.spec import LOW_DIM_KEYS, DatasetSpec
from ..errors import ConfigError
from ..settings import bounded, build, check_ranges, load_yaml, shorthand
from .derived import DERIVED

#: The settings only the image backends (``fusion``, ``pretrained``) read.
IMAGE_SETTINGS = ("cameras", "image_size", "frame_stride", "proprio_keys", "fusion_latent", "fusion_steps",
                  "fusion_batch", "encoder")  # fmt: skip


@dataclass(frozen=True)
class DiscoveryConfig:
    #: per-step features: ``lowdim`` is the observation keys below, each key scaled to unit spread over the data;
    #: ``fusion`` the seed's multi-sensory fusion model (``fusion.py``: cameras and proprioception, learned here);
    #: ``pretrained`` an exported torch image encoder from a local file (``encoder``), beside the proprioception
    features: Literal["lowdim", "fusion", "pretrained"] = "lowdim"
    #: proprioception and the objects seen from the hand: observation keys (``learn.data.spec.LOW_DIM_KEYS``) or
    #: features derived from them (``features.DERIVED``: ``objects_near``, each object's log distance from the hand)
    obs_keys: tuple[str, ...] = ("gripper", "objects_near", "articulations")
    near: float = bounded(0.05, gt=0)  # m: ``objects_near`` is log(distance + near), so closer than this is "at" it
    #: the image backends: which cameras, rendered again from the recorded simulator states (``frames.py``) at this
    #: size, one frame every ``frame_stride`` steps (a leaf's worth); the proprioception beside them
    cameras: tuple[str, ...] = ("agentview", "eye_in_hand")
    image_size: int = bounded(64, ge=8)
    frame_stride: int = bounded(10, ge=1)
    proprio_keys: tuple[str, ...] = ("gripper", "ee_pos")
    fusion_latent: int = bounded(32, ge=1)  # the fusion model's latent (the seed's 32)
    fusion_steps: int = bounded(3000, ge=1)  # its training steps
    fusion_batch: int = bounded(64, ge=1)
    encoder: str = ""  # ``pretrained``: the ``.pt2`` file of ``torch.export.save`` (``pretrained.py``)
    #: ``agglomerative``: BUDS's temporal agglomeration; ``changepoint``: ruptures' kernel change points (a baseline)
    segmenter: Literal["agglomerative", "changepoint"] = "agglomerative"
    leaf: int = bounded(10, ge=1)  # steps of a leaf of the agglomeration
    min_length: int = bounded(35, ge=1)  # steps: a segment this short is not split further
    max_skills: int = bounded(8, ge=1)  # the cap on skills; the walk stops at about twice as many segments
    skills: int = bounded(0, ge=0)  # a fixed number of skills; 0: at most max_skills, short ones merged
    short_skill: float = bounded(35.0, ge=0)  # steps: a skill whose segments average fewer is merged (capped K)
    gamma: float = bounded(0.0, ge=0)  # the RBF affinity's gamma; 0: 1 / the median squared distance
    seed: int = 0

    def __post_init__(self) -> None:
        unknown = [k for k in (*self.obs_keys, *self.proprio_keys) if k not in LOW_DIM_KEYS and k not in DERIVED]
        if unknown:
            known = ", ".join([*LOW_DIM_KEYS, *DERIVED])
            raise ConfigError(f"unknown feature keys {unknown}; known: {known}", "discovery.obs_keys")
        check_ranges(self)

    def key(self) -> str:
        """What the segments depend on, as a short hash: part of a discovery run's id. The image backends'
        settings are left out of a low-dimensional run's, which they do not change."""
        settings = asdict(self)
        if self.features == "lowdim":
            settings = {k: v for k, v in settings.items() if k not in IMAGE_SETTINGS}
        return hashlib.blake2b(json.dumps(settings, sort_keys=True).encode(), digest_size=6).hexdigest()


@dataclass(frozen=True)
class DiscoverConfig:
    """What ``reel discover`` reads: the data and how to segment it (other sections of the file are the learner's)."""

    data: DatasetSpec
    discovery: DiscoveryConfig = field(default_factory=DiscoveryConfig)
    cache: str = ""  # decoded-episode cache; default: <first data directory>/.cache

    @property
    def cache_dir(self) -> Path:
        return Path(self.cache) if self.cache else self.data.directories[0] / ".cache"

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DiscoverConfig:
        data = shorthand(data)
        return build(cls, {k: data[k] for k in ("data", "discovery", "cache") if k in data})

    @classmethod
    def load(cls, path: str | Path, overrides: list[str] = ()) -> DiscoverConfig:
        return load_yaml(cls, path, overrides)
