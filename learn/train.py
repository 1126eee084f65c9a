"""The training loop: AdamW with warm-up and a cosine schedule, gradient clipping, checkpoints, a loss curve.

A run directory holds ``config.json``, ``checkpoints/step-<N>/`` (see ``learn.checkpoint``),
``latest`` (the name of the newest checkpoint, which ``--resume`` continues from) and the
loss curve as ``loss.csv`` and ``loss.png``.

Started by ``torchrun`` (``WORLD_SIZE`` > 1), it trains data-parallel: each process takes
its share of every epoch, DistributedDataParallel averages the gradients (gloo on CPU,
NCCL on GPUs), process 0 writes the run, and at the end the processes compare digests of
their weights (``replicas.json``): replicas that drifted apart are an error.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import random
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.distributed as dist
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader, DistributedSampler

from .checkpoint import load_checkpoint, load_optimizer, save_checkpoint
from .config import TrainConfig
from .data.augment import augment, observation_noise
from .data.dataset import EpisodeDataset, batched, build_datasets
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


def batches(
    dataset: EpisodeDataset, batch_size: int, seed: int, workers: int, rank: int = 0, world: int = 1
) -> Iterator[dict[str, torch.Tensor]]:
    """Shuffled batches, epoch after epoch (this process's share of each epoch when data-parallel)."""
    size = min(batch_size, len(dataset) // world)
    if world > 1:
        sampler = DistributedSampler(dataset, num_replicas=world, rank=rank, shuffle=True, seed=seed, drop_last=True)
        loader = DataLoader(dataset, batch_size=size, sampler=sampler, drop_last=True, num_workers=workers,
                            collate_fn=batched)  # fmt: skip
    else:
        sampler = None
        generator = torch.Generator().manual_seed(seed)
        loader = DataLoader(dataset, batch_size=size, shuffle=True, drop_last=True, num_workers=workers,
                            generator=generator, persistent_workers=workers > 0, collate_fn=batched)  # fmt: skip
    epoch = 0
    while True:
        if sampler is not None:
            sampler.set_epoch(epoch)
        yield from loader
        epoch += 1


def distributed() -> tuple[int, int]:
    """(rank, world size): joins the process group ``torchrun`` describes in the environment, if any."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1
    if not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return dist.get_rank(), world


def weights_digest(policy: torch.nn.Module) -> str:
    digest = hashlib.blake2b(digest_size=16)
    for name, tensor in sorted(policy.state_dict().items()):
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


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
    rank, world = distributed()
    seed_everything(config.seed)
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    if rank == 0:  # one process decodes what is new; the others find it in the cache
        train_set, val_set, stats = build_datasets(config.data, config.cache_dir)
    if world > 1:
        dist.barrier()
    if rank != 0:
        train_set, val_set, stats = build_datasets(config.data, config.cache_dir)
    if len(train_set) == 0:
        raise ValueError(f"the training episodes of {config.data.episodes} have no control steps")
    policy = build_policy(config, train_set)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=config.optim.lr, weight_decay=config.optim.weight_decay)
    step = _resume(out, policy, optimizer) if resume else 0
    # Resumed, the optimizer's groups carry their initial rates, and the schedule picks up at ``step``.
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, schedule(config.optim), last_epoch=step - 1)
    model = DistributedDataParallel(policy) if world > 1 else policy
    writer = rank == 0
    if writer:
        (out / "config.json").write_text(config.to_json())
    stream = batches(train_set, config.optim.batch_size, config.seed + step, config.workers, rank, world)
    curve = _Curve(out / "loss.csv", fresh=step == 0) if writer else None
    loss = val = None
    checkpoint = out / "checkpoints" / f"step-{step}"
    policy.train()
    while step < config.optim.steps:
        batch = next(stream)
        for key in [k for k in batch if k.startswith("image/")]:
            batch[key] = augment(batch[key], config.augment)
        for key in [k for k in batch if k.startswith("obs/")]:
            batch[key] = observation_noise(batch[key], config.augment.obs_noise)
        loss_t = model(batch)
        optimizer.zero_grad(set_to_none=True)
        loss_t.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), config.optim.grad_clip)
        optimizer.step()
        scheduler.step()
        step += 1
        loss = float(loss_t.detach())
        if not math.isfinite(loss):
            raise FloatingPointError(f"the loss became {loss} at step {step}; lower optim.lr or check the data")
        if writer and (step % config.log_every == 0 or step == config.optim.steps):
            val = validation_loss(policy, val_set, config)
            curve.add(step, loss, val)
        progress(step, loss)
        if writer and (step % config.checkpoint_every == 0 or step == config.optim.steps):
            checkpoint = save_checkpoint(out / "checkpoints" / f"step-{step}", policy, config, stats, step, optimizer)
            (out / "latest").write_text(checkpoint.name + "\n")
    if world > 1:
        _check_replicas(policy, out, rank, world)
    if writer:
        curve.plot(out / "loss.png")
    return TrainResult(out, step, loss if loss is not None else float("nan"), val, checkpoint)


def _check_replicas(policy: BCPolicy, out: Path, rank: int, world: int) -> None:
    digests: list[str | None] = [None] * world
    dist.all_gather_object(digests, weights_digest(policy))
    if rank == 0:
        (out / "replicas.json").write_text(json.dumps({"world_size": world, "digests": digests}, indent=2))
    dist.barrier()
    if len(set(digests)) != 1:
        raise RuntimeError(f"the {world} replicas ended with different weights: {digests}")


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
