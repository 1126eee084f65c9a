"""Training configuration: typed dataclasses, loaded from YAML and overridden with ``--set key=value``.

``algo`` names the learner (``learn.registry``) and ``model`` is read as that
algorithm's own config dataclass; ``data`` is the dataset spec, ``optim`` the optimiser and
schedule, ``augment`` the batch augmentations, ``language`` the text encoder that conditions
a multi-task policy on its instruction. ``--set optim.steps=500 --set algo=bc`` changes one
setting; every value, written in the YAML or given with ``--set``, is checked against its
field's type and range (``learn.settings``), and one that does not fit is a one-line
``ConfigError`` quoting it: ``--set optim.steps=abc: optim.steps takes an int >= 1, got 'abc'``.

A config written before algorithms were plugins (``model.policy``, one flat model section
holding every model's fields) still loads: the policy names the algorithm, and the fields
that algorithm does not have are dropped.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .data.augment import AugmentConfig
from .data.language import LanguageConfig
from .data.spec import DatasetSpec
from .errors import ConfigError
from .registry import get_algorithm
from .settings import Text, bounded, build, load_yaml, shorthand


@dataclass(frozen=True)
class OptimConfig:
    lr: float = bounded(1e-4, gt=0)
    weight_decay: float = bounded(0.0, ge=0)
    steps: int = bounded(2000, ge=1)
    warmup_steps: int = bounded(0, ge=0)
    batch_size: int = bounded(100, ge=1)
    grad_clip: float = bounded(10.0, gt=0)


@dataclass(frozen=True)
class RolloutConfig:
    """Selection rollouts while training (``learn.selection``): which checkpoints, how many rollouts, where."""

    every: int = bounded(0, ge=0)  # steps between evaluations (each at a checkpoint); 0: none, the latest acts
    start: int = bounded(0, ge=0)  # the first step worth evaluating (early checkpoints only cost time)
    episodes: int = bounded(10, ge=1)  # rollouts per evaluation
    seed: int = bounded(1000, ge=0)  # evaluation seed of the selection rollouts, apart from reel eval's 0, 1, 2
    max_steps: int = bounded(400, ge=1)  # control steps before a rollout fails
    task: str = ""  # the task to roll out on; "": each task of the training episodes

    def due(self, step: int, last: int) -> bool:
        """Whether the checkpoint of ``step`` is evaluated (the last step of the run always is, when any is)."""
        return self.every > 0 and step >= self.start and (step % self.every == 0 or step == last)


@dataclass(frozen=True)
class TrainConfig:
    data: DatasetSpec
    algo: str = "bc_rnn"
    model: Any = None  # the algorithm's config dataclass; its defaults when None
    out: str = "runs/run"
    optim: OptimConfig = field(default_factory=OptimConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)  # training batches only
    language: LanguageConfig = field(default_factory=LanguageConfig)
    rollout: RolloutConfig = field(default_factory=RolloutConfig)  # checkpoints chosen by success (selection.py)
    seed: int = 0
    #: a checkpoint whose weights and normalisation statistics the run starts from (fine-tuning: a lifelong stage
    #: goes on from the one before); "": a fresh model, statistics of its own data
    init: str = ""
    checkpoint_every: int = bounded(500, ge=1)
    log_every: int = bounded(10, ge=1)
    cache: str = ""  # decoded-episode cache; default: <first data directory>/.cache
    workers: int = bounded(0, ge=0)

    def __post_init__(self) -> None:
        kind = get_algorithm(self.algo).config
        if self.model is None:
            object.__setattr__(self, "model", kind())
        elif not isinstance(self.model, kind):
            raise ConfigError(f"model is a {type(self.model).__name__}; algorithm {self.algo} takes a {kind.__name__}")

    @property
    def cache_dir(self) -> Path:
        return Path(self.cache) if self.cache else self.data.directories[0] / ".cache"

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        if not isinstance(data, dict):
            raise ConfigError(f"a training config is a mapping of settings, got {data!r}")
        # a BUDS config holds its discovery settings too (`reel discover` reads them): not the learner's
        data = _legacy(shorthand({k: v for k, v in data.items() if k != "discovery"}))
        algo = build(_Algo, {"algo": data["algo"]} if "algo" in data else {}).algo
        return build(cls, data, "", {"model": get_algorithm(algo).config})

    @classmethod
    def load(cls, path: str | Path, overrides: list[str] = ()) -> TrainConfig:
        return load_yaml(cls, path, overrides)


@dataclass(frozen=True)
class _Algo:
    algo: str = "bc_rnn"  # read first: it says what ``model`` is


def _legacy(data: dict) -> dict:
    model = data.get("model")
    if "algo" in data or not isinstance(model, dict) or "policy" not in model:
        return data
    algo = model["policy"].text if isinstance(model["policy"], Text) else model["policy"]
    known = {f.name for f in dataclasses.fields(get_algorithm(algo).config)}
    return {**data, "algo": algo, "model": {k: v for k, v in model.items() if k in known}}
