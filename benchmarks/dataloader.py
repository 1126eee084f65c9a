"""Data-loading benchmark: our cached loader against a naive one that decodes the MCAP files every epoch, and
our trainer against a bare torch loop.

Run ``python benchmarks/dataloader.py`` (about 4 minutes) or ``python benchmarks/dataloader.py --quick``
(under a minute, used by a smoke test).

What is measured, and why
-------------------------
Training reads every sample many times, so the loader must not be what a GPU (or these two
cores) waits for, and must not hold the data set in memory. The episodes are synthetic
(``roboreel.recorder.synthetic``: joint states and TCP pose at 100 Hz; actions, objects and
task status at 20 Hz; two 128x128 JPEG cameras at 20 Hz), one sample per 20 Hz control step.

1. Samples/s, low-dimensional: BC-RNN windows (joints, TCP position and orientation, objects;
   history 10, as ``learn/configs/bc_rnn_lowdim.yaml``). Ours: ``build_datasets`` (the cache
   is filled once beforehand, its one-off decode time is printed) and a ``DataLoader`` of
   batches of 100, shuffled, in this process (no workers). Naive: what a first loader does,
   every epoch: decode each episode from its MCAP file (``align_episode``, the same
   decoding), then cut one window per ``__getitem__`` and let ``default_collate`` stack them.
   Both over whole epochs; best of ``repeats``. Targets: ours >= 20,000 samples/s and >= 10x
   the naive loader.
2. The same for images: both cameras at 84x84 with the low-dimensional keys, history 1.
   Targets: >= 2,000 samples/s and >= 10x naive.
3. Peak resident memory of a process reading one epoch of the image loader (this script with
   ``--rss-child``) against the size of the cached frames it
   reads (VmHWM, read by the child itself: a parent's ``ru_maxrss`` of a child counts the
   parent's own pages forked before the exec). Target <= 0.25: frames are read from the cache
   files as batches need them, never loaded whole. The child's imports alone (torch is 220 MB)
   are measured too, to show what the loader itself adds.
4. Training step time: ``learn.train.train`` (the example BC-RNN config: its DataLoader,
   validation every ``log_every`` steps, the loss curve, a checkpoint at the end) against a
   bare loop on the same policy (built from the same seed) and the same batches held in memory:
   forward, backward, gradient clipping, AdamW step. Time per step after a warm-up, best of
   ``repeats``, the two alternating. Target: bare/ours >= 0.95.

The exit code is 0 whatever the results (this is a report) unless something fails.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch
from report import pass_mark, proc_status, run_in_scratch, scratch_parser, version
from rich.console import Console
from rich.progress import track
from rich.table import Table
from torch.utils.data import DataLoader, Dataset, default_collate

from roboreel.learn.config import TrainConfig
from roboreel.learn.data.align import align_episode
from roboreel.learn.data.dataset import EpisodeDataset, Stats, batched, build_datasets, episode_paths, split_episodes
from roboreel.learn.data.spec import DatasetSpec
from roboreel.learn.train import build_model, seed_everything, train
from roboreel.recorder.synthetic import SyntheticSpec, write_synthetic_episode

ROOT = Path(__file__).resolve().parents[1]
BATCH = 100
LOW_DIM_KEYS = ("joint_pos", "ee_pos", "ee_quat", "objects")  # a synthetic episode has no gripper topic


@dataclass(frozen=True)
class Sizes:
    episodes: int
    seconds: float  # per episode
    repeats: int
    train_steps: int


FULL = Sizes(episodes=64, seconds=30.0, repeats=4, train_steps=300)
QUICK = Sizes(episodes=6, seconds=8.0, repeats=1, train_steps=40)


class NaiveDataset(Dataset):
    """Decode every episode from its MCAP file on construction (once per epoch), one window per item."""

    def __init__(self, paths: list[Path], spec: DatasetSpec, stats: Stats) -> None:
        self.spec, self.stats = spec, stats
        self.episodes = [align_episode(p, spec) for p in paths]
        self.index = [(e, t) for e, episode in enumerate(self.episodes) for t in range(len(episode["action"]))]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        e, t = self.index[i]
        episode = self.episodes[e]
        n = len(episode["action"])
        past = np.clip(np.arange(t - self.spec.history + 1, t + 1), 0, n - 1)
        sample = {"action": torch.from_numpy(self.stats.normalize("action", episode["action"][t : t + 1]))}
        for key, array in episode.items():
            if key.startswith("obs/"):
                sample[key] = torch.from_numpy(self.stats.normalize(key, array[past]))
            elif key.startswith("image/"):
                sample[key] = torch.from_numpy(np.ascontiguousarray(array[past].transpose(0, 3, 1, 2)))
        return sample


def _epoch(loader: DataLoader) -> int:
    samples = 0
    for batch in loader:
        samples += len(batch["action"])
    return samples


def ours_rate(dataset: EpisodeDataset, repeats: int) -> float:
    loader = DataLoader(dataset, batch_size=BATCH, shuffle=True, drop_last=True, collate_fn=batched)
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        samples = _epoch(loader)
        best = max(best, samples / (time.perf_counter() - start))
    return best


def naive_rate(paths: list[Path], spec: DatasetSpec, stats: Stats, repeats: int) -> float:
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        dataset = NaiveDataset(paths, spec, stats)
        samples = _epoch(
            DataLoader(dataset, batch_size=BATCH, shuffle=True, drop_last=True, collate_fn=default_collate)
        )
        best = max(best, samples / (time.perf_counter() - start))
    return best


def write_episodes(directory: Path, sizes: Sizes) -> None:
    spec = SyntheticSpec(duration_s=sizes.seconds, image_size=128, camera_hz=20.0, cameras=("agentview", "eye_in_hand"))
    for i in track(range(sizes.episodes), description="writing synthetic episodes", transient=True):
        write_synthetic_episode(directory, f"loader-{i:03d}", spec, seed=i, start_ns=1_700_000_000_000_000_000 + i)


def print_peak_rss() -> None:
    """This process's peak resident bytes, for the parent: VmHWM starts at exec, unlike a parent's ``ru_maxrss`` of
    a child, which counts the parent's own pages forked before it."""
    print(proc_status("self")["VmHWM"])


def child_rss(*args: str) -> int:
    """Peak resident bytes of this script run as a child with ``args`` (it prints them last)."""
    done = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"error: the {args[0]} child failed: {done.stderr[-2000:]}")
    return int(done.stdout.split()[-1])


def rss_child(spec_json: str, cache: str) -> int:
    """One epoch of the image loader (the ``--rss-child`` side of measurement 3); prints the peak RSS."""
    train_set, _, _ = build_datasets(DatasetSpec.from_dict(json.loads(spec_json)), cache)
    _epoch(DataLoader(train_set, batch_size=BATCH, shuffle=True, drop_last=True, collate_fn=batched))
    print_peak_rss()
    return 0


def _mark(marks: dict[int, float], step: int, _loss: float) -> None:
    marks.setdefault(step, time.perf_counter())


def ours_step(config: TrainConfig, sizes: Sizes, rep: int, warmup: int) -> float:
    """Seconds per step of ``learn.train.train`` between steps ``warmup`` and the last."""
    marks: dict[int, float] = {}
    train(replace(config, out=str(Path(config.out) / f"rep-{rep}")), progress=functools.partial(_mark, marks))
    return (marks[sizes.train_steps] - marks[warmup]) / (sizes.train_steps - warmup)


def bare_step(config: TrainConfig, sizes: Sizes, train_set: EpisodeDataset, batches: list, warmup: int) -> float:
    """Seconds per step of a bare torch loop on the same policy, over batches held in memory."""
    seed_everything(config.seed)
    policy = build_model(config, train_set)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=config.optim.lr, weight_decay=config.optim.weight_decay)
    policy.train()
    for step in range(sizes.train_steps):
        if step == warmup:
            start = time.perf_counter()
        loss = policy(batches[step % len(batches)])["loss"]
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), config.optim.grad_clip)
        optimizer.step()
    return (time.perf_counter() - start) / (sizes.train_steps - warmup)


def step_times(config: TrainConfig, sizes: Sizes) -> tuple[float, float]:
    """Best seconds per step of our trainer and of the bare loop (after a warm-up), the two alternating."""
    warmup = max(5, sizes.train_steps // 10)
    train_set, _, _ = build_datasets(config.data, config.cache_dir)
    loader = iter(DataLoader(train_set, batch_size=BATCH, shuffle=True, drop_last=True, collate_fn=batched))
    batches = [next(loader) for _ in range(min(len(train_set) // BATCH, 64))]
    best = {"ours": float("inf"), "bare": float("inf")}
    for rep in range(sizes.repeats):
        for who in ("ours", "bare") if rep % 2 == 0 else ("bare", "ours"):
            seconds = (
                ours_step(config, sizes, rep, warmup)
                if who == "ours"
                else bare_step(config, sizes, train_set, batches, warmup)
            )
            best[who] = min(best[who], seconds)
    return best["ours"], best["bare"]


def run(sizes: Sizes, directory: Path, console: Console) -> None:
    torch.set_num_threads(os.cpu_count() or 1)
    console.print(
        f"python {platform.python_version()}, torch {version('torch')}, numpy {version('numpy')}, "
        f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}",
        highlight=False,
    )
    episodes = directory / "episodes"
    write_episodes(episodes, sizes)
    low = DatasetSpec(str(episodes), obs_keys=LOW_DIM_KEYS, history=10, val_fraction=0.0)
    image = replace(low, cameras=("agentview", "eye_in_hand"), image_size=84, history=1)
    cache = directory / "cache"
    rows = []
    for name, spec in (("low-dim", low), ("image", image)):
        start = time.perf_counter()
        train_set, _, stats = build_datasets(spec, cache)
        decode = time.perf_counter() - start
        paths, _ = split_episodes(episode_paths(spec), spec)
        ours = ours_rate(train_set, sizes.repeats)
        naive = naive_rate(paths, spec, stats, 1)  # one epoch: it decodes every file each time
        rows.append((name, len(train_set), decode, ours, naive))
    frame_bytes = sum(f.stat().st_size for f in cache.rglob("image__*.npy"))
    rss = child_rss("--rss-child", json.dumps(asdict(image)), str(cache))
    baseline = child_rss("--imports-child")
    config = TrainConfig.load(ROOT / "learn/configs/bc_rnn_lowdim.yaml", [
        f"data={episodes}", f"out={directory / 'run'}", f"cache={cache}", f"optim.steps={sizes.train_steps}",
        f"checkpoint_every={sizes.train_steps}", f"data.obs_keys={list(LOW_DIM_KEYS)}",
    ])  # fmt: skip
    ours_step, bare_step = step_times(config, sizes)

    table = Table(title=f"data loading, batches of {BATCH}, best of {sizes.repeats}", title_justify="left")
    for column in ("samples", "per epoch", "cache fill s", "ours samples/s", "naive samples/s", "ours/naive"):
        table.add_column(column, justify="left" if column == "samples" else "right")
    for name, n, decode, ours, naive in rows:
        table.add_row(name, f"{n:,}", f"{decode:.1f}", f"{ours:,.0f}", f"{naive:,.0f}", f"{ours / naive:,.0f}")
    console.print(table)
    console.print(
        f"image loader: peak RSS {rss / 1e6:,.0f} MB reading {frame_bytes / 1e6:,.0f} MB of cached frames; this "
        f"script's imports alone (torch, roboreel) {baseline / 1e6:,.0f} MB, so the loader adds "
        f"{(rss - baseline) / 1e6:,.0f} MB ({(rss - baseline) / frame_bytes:.3f} of the frames)",
        highlight=False,
    )
    console.print(
        f"training step: ours {ours_step * 1e3:.1f} ms, bare torch loop {bare_step * 1e3:.1f} ms "
        f"({config.algo}, batch {config.optim.batch_size}, history {config.data.history})",
        highlight=False,
    )
    (_, _, _, low_ours, low_naive), (_, _, _, img_ours, img_naive) = rows
    console.print("\n[bold]Targets[/bold]")
    checks = [  # what, measured, at least (True) or at most (False), target
        ("low-dim samples/s", low_ours, True, 20_000),
        ("low-dim ours/naive", low_ours / low_naive, True, 10),
        ("image samples/s", img_ours, True, 2_000),
        ("image ours/naive", img_ours / img_naive, True, 10),
        ("image loader peak RSS / cached frames", rss / frame_bytes, False, 0.25),
        ("training step bare/ours", bare_step / ours_step, True, 0.95),
    ]
    for what, value, at_least, target in checks:
        ok = value >= target if at_least else value <= target
        shown = f"{value:,.0f}" if value >= 100 else f"{value:.2f}"
        console.print(f"{what} {shown} {'>=' if at_least else '<='} {target:,}: {pass_mark(ok)}", highlight=False)


def main(argv: list[str] | None = None) -> int:
    parser = scratch_parser(__doc__, "small episodes, one run each (< 1 minute)")
    parser.add_argument("--rss-child", nargs=2, metavar=("SPEC", "CACHE"), help=argparse.SUPPRESS)
    parser.add_argument("--imports-child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.rss_child:
        return rss_child(*args.rss_child)
    if args.imports_child:
        print_peak_rss()
        return 0
    return run_in_scratch(
        functools.partial(run, QUICK if args.quick else FULL), "roboreel-loader-", args.dir, args.keep
    )


if __name__ == "__main__":
    sys.exit(main())
