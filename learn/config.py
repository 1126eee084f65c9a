"""Training configuration: typed dataclasses, loaded from YAML and overridden with ``--set key=value``.

``data`` is the dataset spec, ``model`` the policy, ``optim`` the optimiser and schedule;
``--set model.policy=bc --set optim.steps=500`` changes one field, parsed as YAML (so
numbers, booleans and lists come out typed), and an unknown key is an error naming the
known ones.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .data.augment import AugmentConfig
from .data.spec import DatasetSpec
from .models.policies import ModelConfig


@dataclass(frozen=True)
class OptimConfig:
    lr: float = 1e-4
    weight_decay: float = 0.0
    steps: int = 2000
    warmup_steps: int = 0
    batch_size: int = 100
    grad_clip: float = 10.0


@dataclass(frozen=True)
class TrainConfig:
    data: DatasetSpec
    out: str = "runs/run"
    model: ModelConfig = field(default_factory=ModelConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)  # training batches only
    seed: int = 0
    checkpoint_every: int = 500
    log_every: int = 10
    cache: str = ""  # decoded-episode cache; default: <data.episodes>/.cache
    workers: int = 0

    @property
    def cache_dir(self) -> Path:
        return Path(self.cache) if self.cache else Path(self.data.episodes) / ".cache"

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        return _build(cls, data, "")

    @classmethod
    def load(cls, path: str | Path, overrides: list[str] = ()) -> TrainConfig:
        path = Path(path)
        try:
            data = yaml.safe_load(path.read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise ValueError(f"config {path}: {exc}") from exc
        for item in overrides:
            key, sep, value = item.partition("=")
            if not sep:
                raise ValueError(f"--set {item!r}: write key=value, e.g. optim.steps=500")
            keys, parsed = key.split("."), yaml.safe_load(value)
            if keys == ["data"] and isinstance(parsed, str):
                keys = ["data", "episodes"]  # --set data=DIR keeps the rest of the dataset settings
            _assign(data, keys, parsed)
        return cls.from_dict(data)


#: The nested sections of a training config.
SECTIONS = {"data": DatasetSpec, "model": ModelConfig, "optim": OptimConfig, "augment": AugmentConfig}


def _assign(data: dict, keys: list[str], value: Any) -> None:
    for key in keys[:-1]:
        data = data.setdefault(key, {})
    data[keys[-1]] = value


def _build(kind: type, data: dict[str, Any], where: str):
    known = {f.name: f for f in dataclasses.fields(kind)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ValueError(f"unknown setting {where}{unknown[0]}; known here: {', '.join(sorted(known))}")
    values = {}
    for name, value in data.items():
        nested = SECTIONS.get(name) if kind is TrainConfig else None
        if nested is DatasetSpec and isinstance(value, str):
            value = {"episodes": value}  # data: DIR
        if nested is not None:
            values[name] = _build(nested, value or {}, f"{name}.")
        elif isinstance(value, list):
            values[name] = tuple(value)
        else:
            values[name] = value
    try:
        return kind(**values)
    except TypeError as exc:
        raise ValueError(f"{where or 'config'}: {exc}") from exc
