"""Checkpoints: ``safetensors`` weights, the JSON config, the normalisation statistics; never a pickle.

A checkpoint directory holds ``model.safetensors``, ``config.json``, ``stats.json`` and
``meta.json`` (step, observation shapes); ``optimizer.safetensors`` + ``optimizer.json`` let a
run resume exactly. Loading rebuilds the policy from the config and reads the weights with
``safetensors`` (no code runs from the file).
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file

from .config import TrainConfig
from .data.dataset import Stats
from .models.policies import BCPolicy, make_policy


@dataclass
class Checkpoint:
    policy: BCPolicy
    config: TrainConfig
    stats: Stats
    step: int
    low_dims: dict[str, int]
    cameras: list[str]


def save_checkpoint(
    directory: str | Path,
    policy: BCPolicy,
    config: TrainConfig,
    stats: Stats,
    step: int,
    optimizer: torch.optim.Optimizer | None = None,
) -> Path:
    """Write the checkpoint into ``directory`` (a temporary one renamed over it: never half written)."""
    directory = Path(directory)
    tmp = directory.with_name(f".{directory.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    save_file({k: v.contiguous() for k, v in policy.state_dict().items()}, tmp / "model.safetensors")
    (tmp / "config.json").write_text(config.to_json())
    (tmp / "stats.json").write_text(stats.to_json())
    meta = {"step": step, "low_dims": policy.encoder.low_dims, "cameras": policy.encoder.cameras}
    (tmp / "meta.json").write_text(json.dumps(meta, indent=2))
    if optimizer is not None:
        tensors, layout = _flatten_optimizer(optimizer.state_dict())
        save_file(tensors, tmp / "optimizer.safetensors")
        (tmp / "optimizer.json").write_text(json.dumps(layout))
    if directory.exists():
        shutil.rmtree(directory)
    os.replace(tmp, directory)
    return directory


def load_checkpoint(directory: str | Path) -> Checkpoint:
    directory = Path(directory)
    missing = [
        n for n in ("model.safetensors", "config.json", "stats.json", "meta.json") if not (directory / n).exists()
    ]
    if missing:
        raise ValueError(f"{directory} is not a checkpoint: {', '.join(missing)} missing")
    config = TrainConfig.from_dict(json.loads((directory / "config.json").read_text()))
    meta = json.loads((directory / "meta.json").read_text())
    stats = Stats.from_json((directory / "stats.json").read_text())
    action_dim = len(stats["action"].mean)
    policy = make_policy(config.model, meta["low_dims"], meta["cameras"], action_dim)
    policy.load_state_dict(load_file(directory / "model.safetensors"))
    policy.eval()
    return Checkpoint(policy, config, stats, meta["step"], meta["low_dims"], meta["cameras"])


def load_optimizer(directory: str | Path, optimizer: torch.optim.Optimizer) -> None:
    directory = Path(directory)
    layout = json.loads((directory / "optimizer.json").read_text())
    optimizer.load_state_dict(_unflatten_optimizer(load_file(directory / "optimizer.safetensors"), layout))


def _flatten_optimizer(state: dict) -> tuple[dict[str, torch.Tensor], dict]:
    """Tensors out of an optimizer's state dict (for safetensors), the rest as JSON."""
    tensors, layout = {}, {"param_groups": state["param_groups"], "state": {}}
    for pid, values in state["state"].items():
        entry = {}
        for name, value in values.items():
            if torch.is_tensor(value):
                tensors[f"{pid}.{name}"] = value.contiguous()
                entry[name] = {"tensor": f"{pid}.{name}"}
            else:
                entry[name] = value
        layout["state"][str(pid)] = entry
    return tensors, layout


def _unflatten_optimizer(tensors: dict[str, torch.Tensor], layout: dict) -> dict:
    state = {}
    for pid, values in layout["state"].items():
        state[int(pid)] = {
            k: tensors[v["tensor"]] if isinstance(v, dict) and "tensor" in v else v for k, v in values.items()
        }
    return {"state": state, "param_groups": layout["param_groups"]}
