"""The training loop: AdamW with warm-up and a cosine schedule, gradient clipping, checkpoints, a loss curve.

A run directory holds ``config.json``, ``checkpoints/step-<N>/`` (see ``learn.checkpoint``),
``latest`` (the name of the newest checkpoint, which ``--resume`` continues from) and the
loss curve as ``loss.csv`` and ``loss.png``.
"""

from __future__ import annotations

import csv
import math
import random
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.data import DataLoader

from .checkpoint import load_checkpoint, load_optimizer, save_checkpoint
from .config import TrainConfig
from .data.augment import augment
from .data.dataset import EpisodeDataset, build_datasets
from .models.policies import BCPolicy, make_policy

#: Validation batches averaged at each logging step.
VAL_BATCHES = 4


@dataclass(frozen=True)
class TrainResult:
    out: Path
    steps: int
    train_loss: float
    val_loss: float | None
    checkpoint: Path


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def schedule(optim) -> Callable[[int], float]:
    """Linear warm-up, then a cosine from 1 to 0 over the remaining steps."""

    def factor(step: int) -> float:
        if step < optim.warmup_steps:
            return (step + 1) / optim.warmup_steps
        span = max(1, optim.steps - optim.warmup_steps)
        return 0.5 * (1 + math.cos(math.pi * min(1.0, (step - optim.warmup_steps) / span)))

    return factor


def batches(dataset: EpisodeDataset, batch_size: int, seed: int, workers: int) -> Iterator[dict[str, torch.Tensor]]:
    """Shuffled batches, epoch after epoch."""
    generator = torch.Generator().manual_seed(seed)
    loader = DataLoader(
        dataset,
        batch_size=min(batch_size, len(dataset)),
        shuffle=True,
        drop_last=True,
        num_workers=workers,
        generator=generator,
        persistent_workers=workers > 0,
    )
    while True:
        yield from loader


def build_policy(config: TrainConfig, train: EpisodeDataset) -> BCPolicy:
    first = train.episodes[0]
    low_dims = {k.removeprefix("obs/"): v.shape[1] for k, v in first.items() if k.startswith("obs/")}
    return make_policy(config.model, low_dims, list(config.data.cameras), first["action"].shape[1])


@torch.no_grad()
def validation_loss(policy: BCPolicy, val: EpisodeDataset, config: TrainConfig) -> float | None:
    if len(val) == 0:
        return None
    policy.eval()
    stream = batches(val, config.optim.batch_size, config.seed, 0)
    losses = [float(policy.loss(next(stream)).detach()) for _ in range(VAL_BATCHES)]
    policy.train()
    return float(np.mean(losses))


def train(
    config: TrainConfig, *, resume: bool = False, progress: Callable[[int, float], None] = lambda s, loss: None
) -> TrainResult:
    seed_everything(config.seed)
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    train_set, val_set, stats = build_datasets(config.data, config.cache_dir)
    if len(train_set) == 0:
        raise ValueError(f"the training episodes of {config.data.episodes} have no control steps")
    policy = build_policy(config, train_set)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=config.optim.lr, weight_decay=config.optim.weight_decay)
    step = _resume(out, policy, optimizer) if resume else 0
    # Resumed, the optimizer's groups carry their initial rates, and the schedule picks up at ``step``.
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, schedule(config.optim), last_epoch=step - 1)
    (out / "config.json").write_text(config.to_json())
    stream = batches(train_set, config.optim.batch_size, config.seed + step, config.workers)
    curve = _Curve(out / "loss.csv", fresh=step == 0)
    loss = val = None
    checkpoint = out / "checkpoints" / f"step-{step}"
    policy.train()
    while step < config.optim.steps:
        batch = next(stream)
        for key in [k for k in batch if k.startswith("image/")]:
            batch[key] = augment(batch[key], config.augment)
        loss_t = policy.loss(batch)
        optimizer.zero_grad(set_to_none=True)
        loss_t.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), config.optim.grad_clip)
        optimizer.step()
        scheduler.step()
        step += 1
        loss = float(loss_t.detach())
        if not math.isfinite(loss):
            raise FloatingPointError(f"the loss became {loss} at step {step}; lower optim.lr or check the data")
        if step % config.log_every == 0 or step == config.optim.steps:
            val = validation_loss(policy, val_set, config)
            curve.add(step, loss, val)
        progress(step, loss)
        if step % config.checkpoint_every == 0 or step == config.optim.steps:
            checkpoint = save_checkpoint(out / "checkpoints" / f"step-{step}", policy, config, stats, step, optimizer)
            (out / "latest").write_text(checkpoint.name + "\n")
    curve.plot(out / "loss.png")
    return TrainResult(out, step, loss if loss is not None else float("nan"), val, checkpoint)


def _resume(out: Path, policy: BCPolicy, optimizer) -> int:
    latest = out / "latest"
    if not latest.exists():
        raise ValueError(f"{out} has no checkpoint to resume from (no {latest})")
    directory = out / "checkpoints" / latest.read_text().strip()
    saved = load_checkpoint(directory)
    policy.load_state_dict(saved.policy.state_dict())
    load_optimizer(directory, optimizer)
    return saved.step


class _Curve:
    """The loss curve, appended to a CSV as training goes and drawn as a PNG at the end."""

    def __init__(self, path: Path, *, fresh: bool) -> None:
        self.path = path
        if fresh or not path.exists():
            path.write_text("step,train_loss,val_loss\n")

    def add(self, step: int, loss: float, val: float | None) -> None:
        with open(self.path, "a", newline="") as f:
            csv.writer(f).writerow([step, f"{loss:.6g}", "" if val is None else f"{val:.6g}"])

    def plot(self, png: Path, size: tuple[int, int] = (640, 360)) -> None:
        with open(self.path) as f:
            rows = list(csv.DictReader(f))
        if len(rows) < 2:
            return
        canvas = np.full((size[1], size[0], 3), 255, np.uint8)
        steps = np.array([float(r["step"]) for r in rows])
        series = {"train_loss": (200, 80, 0), "val_loss": (0, 120, 220)}
        values = {k: np.array([float(r[k]) if r[k] else np.nan for r in rows]) for k in series}
        lo = np.nanmin([np.nanmin(v) for v in values.values() if np.isfinite(v).any()])
        hi = np.nanmax([np.nanmax(v) for v in values.values() if np.isfinite(v).any()])
        margin = 40
        for name, colour in series.items():
            v = values[name]
            ok = np.isfinite(v)
            if ok.sum() < 2:
                continue
            x = margin + (steps[ok] - steps[0]) / max(1.0, steps[-1] - steps[0]) * (size[0] - 2 * margin)
            y = size[1] - margin - (v[ok] - lo) / max(1e-12, hi - lo) * (size[1] - 2 * margin)
            cv2.polylines(canvas, [np.stack([x, y], 1).astype(np.int32)], False, colour, 2, cv2.LINE_AA)
            cv2.putText(
                canvas,
                name,
                (margin + 10, 20 + 18 * list(series).index(name)),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.5,
                colour,
                1,
            )
        cv2.putText(canvas, f"{hi:.3g}", (2, margin), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
        cv2.putText(canvas, f"{lo:.3g}", (2, size[1] - margin), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
        cv2.putText(
            canvas, f"step {int(steps[-1])}", (size[0] - 110, size[1] - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1
        )
        cv2.imwrite(str(png), canvas)
