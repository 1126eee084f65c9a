"""Checkpoints: ``safetensors`` weights, the JSON config, the normalisation statistics; never a pickle.

A checkpoint directory holds ``model.safetensors``, ``config.json``, ``stats.json`` and
``meta.json`` (the algorithm, the step, the shapes the model was built for);
``optimizer.safetensors`` + ``optimizer.json`` let a run resume exactly. Loading looks the
algorithm up in the registry, has it build its module from the config and shapes, and reads
the weights with ``safetensors`` (no code runs from the file). A checkpoint written before
algorithms were plugins has no algorithm in its meta: its config's ``model.policy`` names it.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file
from torch import nn

from .config import TrainConfig
from .data.dataset import Stats
from .errors import CheckpointError
from .registry import Shapes, get_algorithm


@dataclass
class Checkpoint:
    algo: str
    model: nn.Module  # what the algorithm's ``build`` made, with the trained weights, in eval mode
    config: TrainConfig
    stats: Stats
    step: int
    shapes: Shapes


def save_checkpoint(
    directory: str | Path,
    model: nn.Module,
    config: TrainConfig,
    stats: Stats,
    shapes: Shapes,
    step: int,
    optimizer: torch.optim.Optimizer | None = None,
) -> Path:
    """Write the checkpoint into ``directory`` (a temporary one renamed over it: never half written)."""
    directory = Path(directory)
    tmp = directory.with_name(f".{directory.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    save_file({k: v.contiguous() for k, v in model.state_dict().items()}, tmp / "model.safetensors")
    (tmp / "config.json").write_text(config.to_json())
    (tmp / "stats.json").write_text(stats.to_json())
    meta = {"algo": config.algo, "step": step, **asdict(shapes)}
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
        raise CheckpointError(f"{directory} is not a checkpoint: {', '.join(missing)} missing")
    config = TrainConfig.from_dict(json.loads((directory / "config.json").read_text()))
    meta = json.loads((directory / "meta.json").read_text())
    stats = Stats.from_json((directory / "stats.json").read_text())
    algo = meta.get("algo", config.algo)
    shapes = Shapes(
        low_dims=meta["low_dims"],
        cameras=tuple(meta["cameras"]),
        action_dim=meta.get("action_dim", len(stats["action"].mean)),
        language_dim=meta.get("language_dim", 0),
        skills=meta.get("skills", 0),
        instructions=tuple(meta.get("instructions", ())),
    )
    model = get_algorithm(algo).build(config, shapes)
    try:
        model.load_state_dict(load_file(directory / "model.safetensors"))
    except RuntimeError as exc:  # torch's message lists every key; its first line and one of them say enough
        detail = next((line.strip() for line in str(exc).splitlines()[1:] if line.strip()), str(exc))[:300]
        raise CheckpointError(
            f"{directory}: its weights do not fit the {algo} model this roboreel builds ({detail}); it was saved by a "
            f"version whose {algo} model differs: train it again, or act with the version that wrote it"
        ) from None
    model.eval()
    return Checkpoint(algo, model, config, stats, meta["step"], shapes)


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
