"""The training loop: AdamW with warm-up and a cosine schedule, gradient clipping, checkpoints, the curves.

It trains whatever the config's algorithm builds (``learn.registry``): one module
whose ``forward(batch)`` gives named losses, ``"loss"`` the one minimised. A run directory
holds ``config.json``, ``checkpoints/step-<N>/`` (see ``learn.checkpoint``), ``latest`` (the
name of the newest checkpoint, which ``--resume`` continues from) and the curves
(``learn.curves``: ``train.rrd``, ``loss.csv``, ``loss.png``). The directory is made once the
data is read and the model built; a run that fails before its first checkpoint removes it.
A requested stop (``stop``: SIGTERM and the like, ``cli.stopping``) ends the run after the step
under way, with a checkpoint of that step, so ``--resume`` goes on from exactly there: the
optimizer's state (AdamW's moments and step counts) is in the checkpoint, and the learning-rate
schedule is a function of the step, restored from it.

Started by ``torchrun`` (``WORLD_SIZE`` > 1), it trains data-parallel: each process takes
its share of every epoch, DistributedDataParallel averages the gradients (gloo on CPU,
NCCL on GPUs), process 0 writes the run, and at the end the processes compare digests of
their weights (``replicas.json``): replicas that drifted apart are an error.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import random
import shutil
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader, DistributedSampler

from .acting import BEST_FILE
from .checkpoint import load_checkpoint, load_optimizer, save_checkpoint
from .config import TrainConfig
from .curves import TrainingLog
from .data.augment import augment, observation_noise
from .data.dataset import EpisodeDataset, batched, build_datasets
from .data.language import text_encoder
from .errors import CheckpointError, TrainingError
from .registry import Shapes, get_algorithm
from .selection import RECORD_FILE, Selected, Selection

#: Validation batches averaged at each logging step.
VAL_BATCHES = 4


@dataclass(frozen=True)
class TrainResult:
    out: Path
    steps: int
    train_loss: float
    val_loss: float | None
    checkpoint: Path
    recording: Path | None  # the curves' rerun recording (process 0 writes it)
    stopped: bool = False  # a stop was requested before ``config.optim.steps``; ``checkpoint`` is where it stopped
    selected: Selected | None = None  # the checkpoint the selection rollouts chose, when the run rolled out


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


def data_shapes(train: EpisodeDataset) -> Shapes:
    first = train.episodes[0]
    return Shapes(
        low_dims={k.removeprefix("obs/"): v.shape[1] for k, v in first.items() if k.startswith("obs/")},
        cameras=tuple(train.spec.cameras),
        action_dim=first["action"].shape[1],
        language_dim=0 if train.language is None else train.language.shape[1],
        skills=train.skills,
        instructions=train.instructions,
    )


def build_model(config: TrainConfig, train: EpisodeDataset) -> torch.nn.Module:
    """The config's algorithm's module, for the shapes of the training data."""
    return get_algorithm(config.algo).build(config, data_shapes(train))


@torch.no_grad()
def validation_loss(model: torch.nn.Module, val: EpisodeDataset, config: TrainConfig) -> float | None:
    if len(val) == 0:
        return None
    model.eval()
    stream = batches(val, config.optim.batch_size, config.seed, 0)
    losses = [float(model(next(stream))["loss"].detach()) for _ in range(VAL_BATCHES)]
    model.train()
    return float(np.mean(losses))


def train(
    config: TrainConfig,
    *,
    resume: bool = False,
    progress: Callable[[int, float], None] = lambda s, loss: None,
    live: str | None = None,
    stop: threading.Event | None = None,
    until: int | None = None,
) -> TrainResult:
    """Train ``config``; ``live`` is a rerun gRPC URL the curves also stream to (``learn.curves``); a set ``stop``
    ends the run early, checkpointed; ``until`` ends it at that step, checkpointed (the schedule stays that of
    ``optim.steps``: a run trained in pieces, resumed at each, is the run trained in one go with the data
    stream restarted at each piece)."""
    rank, world = distributed()
    seed_everything(config.seed)
    out = Path(config.out)
    language = text_encoder(config.language)
    start = load_checkpoint(config.init) if config.init else None
    known = None if start is None else start.stats
    if rank == 0:  # one process decodes what is new; the others find it in the cache
        train_set, val_set, stats = build_datasets(config.data, config.cache_dir, language, known)
    if world > 1:
        dist.barrier()
    if rank != 0:
        train_set, val_set, stats = build_datasets(config.data, config.cache_dir, language, known)
    if len(train_set) == 0:
        raise TrainingError(f"the training episodes of {config.data.episodes} have no control steps")
    shapes, policy = data_shapes(train_set), build_model(config, train_set)
    if start is not None and not resume:
        policy.load_state_dict(start.model.state_dict())
    optimizer = torch.optim.AdamW(policy.parameters(), lr=config.optim.lr, weight_decay=config.optim.weight_decay)
    step = _resume(out, policy, optimizer) if resume else 0
    last = config.optim.steps if until is None else min(until, config.optim.steps)
    # Resumed, the optimizer's groups carry their initial rates, and the schedule picks up at ``step``.
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, schedule(config.optim), last_epoch=step - 1)
    model = DistributedDataParallel(policy) if world > 1 else policy
    writer = rank == 0
    with _run_folder(out, writer):
        if writer:
            (out / "config.json").write_text(config.to_json())
        selection = _selection(config, out, resume, train_set.tasks) if writer and config.rollout.every else None
        stream = batches(train_set, config.optim.batch_size, config.seed + step, config.workers, rank, world)
        log = TrainingLog(out, start_step=step, live=live) if writer else None
        loss = val = None
        checkpoint = out / "checkpoints" / f"step-{step}"
        stopped = False
        policy.train()

        def save() -> Path:
            directory = out / "checkpoints" / f"step-{step}"
            saved = save_checkpoint(directory, policy, config, stats, shapes, step, optimizer)
            (out / "latest").write_text(saved.name + "\n")
            return saved

        while step < last:
            if stop is not None and _stop_requested(stop, world):
                stopped = True
                if writer and not (checkpoint.name == f"step-{step}" and checkpoint.exists()):
                    checkpoint = save()
                break
            batch = next(stream)
            for key in [k for k in batch if k.startswith("image/")]:
                batch[key] = augment(batch[key], config.augment)
            for key in [k for k in batch if k.startswith("obs/")]:
                batch[key] = observation_noise(batch[key], config.augment.obs_noise)
            losses = model(batch)
            optimizer.zero_grad(set_to_none=True)
            losses["loss"].backward()
            grad_norm = float(torch.nn.utils.clip_grad_norm_(policy.parameters(), config.optim.grad_clip))
            lr = optimizer.param_groups[0]["lr"]  # the rate this step is taken with
            optimizer.step()
            scheduler.step()
            step += 1
            loss = float(losses["loss"].detach())
            if not math.isfinite(loss):
                raise TrainingError(f"the loss became {loss} at step {step}; lower optim.lr or check the data")
            if writer:
                log.step(step, {name: float(value.detach()) for name, value in losses.items()}, lr, grad_norm)
            if writer and (step % config.log_every == 0 or step == config.optim.steps):
                val = validation_loss(policy, val_set, config)
                log.row(step, loss, val, lr, grad_norm)
            progress(step, loss)
            rolls_out = config.rollout.due(step, config.optim.steps)
            if writer and (step % config.checkpoint_every == 0 or step == config.optim.steps or rolls_out):
                checkpoint = save()
            if selection is not None and rolls_out:
                log.success(step, selection.evaluate(checkpoint))
        if writer and not stopped and not (out / "checkpoints" / f"step-{step}").exists():
            checkpoint = save()  # a piece that ended between checkpoints (or before the first step)
        if world > 1:
            _check_replicas(policy, out, rank, world)
        if writer:
            log.close(out / "loss.png")
        recording = log.rrd if writer else None
        train_loss = loss if loss is not None else float("nan")
        best = selection.best() if selection is not None else None
        return TrainResult(out, step, train_loss, val, checkpoint, recording, stopped, best)


def _selection(config: TrainConfig, out: Path, resume: bool, trained_on: tuple[str, ...]) -> Selection:
    """The run's checkpoint selection: on ``rollout.task``, else on every task of its training episodes."""
    if not resume:  # a run trained afresh in an old folder chooses among its own checkpoints only
        for name in (BEST_FILE, RECORD_FILE):
            (out / name).unlink(missing_ok=True)
    tasks = [config.rollout.task] if config.rollout.task else sorted(set(trained_on))
    return Selection(out, config.rollout, [t for t in tasks if t])


@contextlib.contextmanager
def _run_folder(out: Path, writer: bool) -> Iterator[None]:
    """The run folder, made now that the data is read and the model built; removed again if training fails before
    its first checkpoint (a failed run leaves nothing behind, an interrupted one keeps what it saved)."""
    created = writer and not out.exists()
    if writer:
        out.mkdir(parents=True, exist_ok=True)
    try:
        yield
    except BaseException:
        if created and not (out / "latest").exists():
            shutil.rmtree(out, ignore_errors=True)
        raise


def _stop_requested(stop: threading.Event, world: int) -> bool:
    """Whether to stop before the next step: data-parallel, once any process was asked (each gets its own
    signal, not at the same step, and a process that steps alone waits forever for the others' gradients)."""
    if world == 1:
        return stop.is_set()
    flag = torch.tensor([float(stop.is_set())], device="cuda" if dist.get_backend() == "nccl" else "cpu")
    dist.all_reduce(flag, op=dist.ReduceOp.MAX)
    return bool(flag.item())


def _check_replicas(policy: torch.nn.Module, out: Path, rank: int, world: int) -> None:
    digests: list[str | None] = [None] * world
    dist.all_gather_object(digests, weights_digest(policy))
    if rank == 0:
        (out / "replicas.json").write_text(json.dumps({"world_size": world, "digests": digests}, indent=2))
    dist.barrier()
    if len(set(digests)) != 1:
        raise RuntimeError(f"the {world} replicas ended with different weights: {digests}")


def _resume(out: Path, policy: torch.nn.Module, optimizer) -> int:
    latest = out / "latest"
    if not latest.exists():
        raise CheckpointError(f"{out} has no checkpoint to resume from (no {latest}): train it without --resume")
    directory = out / "checkpoints" / latest.read_text().strip()
    saved = load_checkpoint(directory)
    policy.load_state_dict(saved.model.state_dict())
    load_optimizer(directory, optimizer)
    return saved.step
