"""``reel train``: train a policy from episodes with a config file (and ``--set`` overrides)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from roboreel.learn.config import TrainConfig
from roboreel.learn.train import train

from .render import console, table


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    cmd = subparsers.add_parser(
        "train",
        help="train a policy (BC, BC-RNN, BC-Transformer) from episodes",
        description="Train a policy from the episodes a config names. The config is YAML (examples in "
        "learn/configs/); --set key=value overrides one setting (e.g. --set data=demos --set optim.steps=500). "
        "Writes checkpoints (safetensors weights, JSON config, normalisation statistics) every "
        "checkpoint_every steps and at the end, and the loss curve as loss.csv and loss.png.",
    )
    cmd.add_argument("--config", type=Path, required=True, help="training config (YAML)")
    cmd.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                     help="override a setting, e.g. model.policy=bc or data.history=5 (repeatable)")  # fmt: skip
    cmd.add_argument("--resume", action="store_true", help="continue the run in `out` from its latest checkpoint")
    cmd.set_defaults(run=run_train)


def run_train(args: argparse.Namespace) -> int:
    config = TrainConfig.load(args.config, args.overrides)
    if int(os.environ.get("RANK", "0")) != 0:  # a torchrun replica: process 0 reports
        train(config, resume=args.resume)
        return 0
    columns = (TextColumn("training"), BarColumn(), MofNCompleteColumn(), TextColumn("loss {task.fields[loss]}"),
               TimeRemainingColumn())  # fmt: skip
    with Progress(*columns, console=console, transient=True) as progress:
        bar = progress.add_task("train", total=config.optim.steps, loss="-")
        result = train(
            config,
            resume=args.resume,
            progress=lambda step, loss: progress.update(bar, completed=step, loss=f"{loss:.4f}"),
        )
    rows = [
        ("policy", f"{config.model.policy} ({config.model.head})"),
        ("steps", f"{result.steps:,}"),
        ("train loss", f"{result.train_loss:.4f}"),
        ("validation loss", "-" if result.val_loss is None else f"{result.val_loss:.4f}"),
        ("checkpoint", str(result.checkpoint)),
        ("loss curve", f"{result.out / 'loss.csv'}, {result.out / 'loss.png'}"),
    ]
    console.print(table(f"trained {result.out}", ["", ""], rows))
    return 0
