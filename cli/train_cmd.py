"""``reel train``: train a policy from episodes with a config file (and ``--set`` overrides), curves in rerun."""

from __future__ import annotations

import argparse
import os
import subprocess
from pathlib import Path

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from roboreel.learn.config import TrainConfig
from roboreel.learn.curves import serve_web, spawn_viewer
from roboreel.learn.train import TrainResult, train

from .render import console, table
from .stopping import StopRequest


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    cmd = subparsers.add_parser(
        "train",
        help="train a policy (bc, bc_rnn, bc_transformer or another registered algorithm) from episodes",
        description="Train a policy from the episodes a config names. The config is YAML (examples in "
        "learn/configs/): `algo` names the algorithm and `model` holds its settings; --set key=value overrides one "
        "setting (e.g. --set data=demos --set optim.steps=500), checked against its type and range. Writes "
        "checkpoints (safetensors weights, JSON config, normalisation statistics) every checkpoint_every steps and "
        "at the end, and the curves (train and validation loss, learning rate, gradient norm) to a rerun recording "
        "train.rrd, loss.csv and loss.png in the run folder.",
    )
    cmd.add_argument("--config", type=Path, required=True, help="training config (YAML)")
    cmd.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                     help="override a setting, e.g. algo=bc or data.history=5 (repeatable)")  # fmt: skip
    cmd.add_argument("--resume", action="store_true", help="continue the run in `out` from its latest checkpoint")
    cmd.add_argument("--skip-corrupt", action="store_true", help="build the dataset from the rest when some "
                     "episode files are corrupt or unreadable, naming each (--set data.skip_corrupt=true)")  # fmt: skip
    live = cmd.add_mutually_exclusive_group()
    live.add_argument("--spawn", action="store_true", help="show the curves live in a rerun viewer on this machine")
    live.add_argument("--serve", action="store_true", help="show the curves live in a web viewer on 127.0.0.1 "
                      "(from elsewhere: ssh -L) until Ctrl-C")  # fmt: skip
    cmd.set_defaults(run=run_train, graceful=True)


def run_train(args: argparse.Namespace) -> int:
    config = TrainConfig.load(args.config, args.overrides + ["data.skip_corrupt=true"] * args.skip_corrupt)
    if int(os.environ.get("RANK", "0")) != 0:  # a torchrun replica: process 0 reports
        train(config, resume=args.resume, stop=args.stop)
        return 0
    server: subprocess.Popen | None = None
    live = None
    if args.spawn:
        live = spawn_viewer()
    elif args.serve:
        server, live, page = serve_web()
        console.print(f"curves live at {page}")
    try:
        _train(config, args.resume, live, args.stop)
        if server is not None and not args.stop.is_set():
            console.print("serving the web viewer; Ctrl-C stops it")
            while server.poll() is None and not args.stop.wait(1):
                pass
    finally:
        if server is not None:
            server.terminate()
    return 0


def _train(config: TrainConfig, resume: bool, live: str | None, stop: StopRequest) -> None:
    columns = (TextColumn("training"), BarColumn(), MofNCompleteColumn(), TextColumn("loss {task.fields[loss]}"),
               TimeRemainingColumn())  # fmt: skip
    with Progress(*columns, console=console, transient=True) as progress:
        bar = progress.add_task("train", total=config.optim.steps, loss="-")
        result = train(
            config,
            resume=resume,
            progress=lambda step, loss: progress.update(bar, completed=step, loss=f"{loss:.4f}"),
            live=live,
            stop=stop,
        )
    head = getattr(config.model, "head", None)
    rows = [
        ("algorithm", config.algo + (f" ({head} head)" if head else "")),
        ("steps", f"{result.steps:,}"),
        ("train loss", f"{result.train_loss:.4f}"),
        ("validation loss", "-" if result.val_loss is None else f"{result.val_loss:.4f}"),
        ("checkpoint", str(result.checkpoint)),
        *_selected(result),
        ("curves", f"{result.recording} (rerun), {result.out / 'loss.csv'}, {result.out / 'loss.png'}"),
    ]
    console.print(table(f"trained {result.out}", ["", ""], rows))
    if result.stopped:
        console.print(f"{stop.reason} at step {result.steps} of {config.optim.steps}; the same command with --resume "
                      "continues from its checkpoint")  # fmt: skip


def _selected(result: TrainResult) -> list[tuple[str, str]]:
    """The summary's row for the checkpoint the selection rollouts chose, if the run rolled out."""
    chosen = result.selected
    if chosen is None:
        return []
    record = result.out / "selection.json"
    return [("acts with", f"{chosen.checkpoint}: {chosen.success_rate:.0%} of {chosen.rollouts} rollouts ({record})")]
