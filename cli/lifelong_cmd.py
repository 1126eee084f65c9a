"""``reel lifelong``: tasks learned one stage after another (LIBERO's protocol), and LIBERO's metrics of a run."""

from __future__ import annotations

import argparse
from pathlib import Path

from roboreel.learn.lifelong.metrics import Metrics, across_seeds, load_results, metrics

from .render import console, print_json, table


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    cmd = subparsers.add_parser(
        "lifelong",
        help="lifelong imitation learning: tasks learned stage after stage; LIBERO's FWT / NBT / AUC",
        description="Lifelong imitation learning as LIBERO measures it. `reel lifelong metrics FILE.json` computes "
        "forward transfer (FWT), negative backward transfer (NBT: forgetting, lower is better) and the area under "
        "the success curve (AUC) from a run's results file.",
    )
    sub = cmd.add_subparsers(dest="lifelong_command", metavar="COMMAND", required=True)
    shown = sub.add_parser(
        "metrics",
        help="FWT, NBT and AUC of one or more results files",
        description="FWT, NBT and AUC (LIBERO's definitions, the base stage as stage 1) of each results file "
        '({"stages": [{"tasks": [...], "during": {task: [success at each checkpoint]}, "after": {earlier task: '
        "success of the stage's kept model}}, ...]}), per task and over the run; with several files (seeds), "
        "their mean ± standard error.",
    )
    shown.add_argument("files", type=Path, nargs="+", metavar="FILE.json", help="results.json of a run (or several)")
    shown.add_argument("--json", action="store_true", help="print the metrics as JSON")
    shown.set_defaults(run=run_metrics)


def run_metrics(args: argparse.Namespace) -> int:
    runs = [metrics(load_results(path)) for path in args.files]
    if args.json:
        if len(runs) == 1:
            print_json(runs[0].to_dict())
        else:
            summary = {k: None if s is None else {"mean": s.mean, "stderr": s.stderr, "values": list(s.values)}
                       for k, s in across_seeds(runs).items()}  # fmt: skip
            print_json({**summary, "runs": {str(p): m.to_dict() for p, m in zip(args.files, runs, strict=True)}})
        return 0
    for path, run in zip(args.files, runs, strict=True):
        console.print(_task_table(str(path), run))
    if len(runs) > 1:
        rows = [(k.upper(), "-" if s is None else str(s)) for k, s in across_seeds(runs).items()]
        console.print(table(f"over {len(runs)} runs (mean ± standard error)", ["metric", "value"], rows))
    return 0


def _task_table(title: str, run: Metrics):
    rows = [(name, f"{t.fwt:.2f}", _value(t.nbt), f"{t.auc:.2f}") for name, t in run.tasks.items()]
    rows.append(("all tasks", f"{run.fwt:.2f}", _value(run.nbt), f"{run.auc:.2f}"))
    return table(title, ["task", "FWT", "NBT", "AUC"], rows, right=("FWT", "NBT", "AUC"))


def _value(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"
