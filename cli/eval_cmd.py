"""``reel eval``: closed-loop rollouts of a trained policy, each recorded as an episode; success per seed."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.progress import Progress

from roboreel.control.tasks.variants import VARIANTS
from roboreel.learn.evaluate import evaluate

from .render import console, table


def _seeds(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(s) for s in text.split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"seeds are integers separated by commas, e.g. 0,1,2 ({exc})") from exc


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    cmd = subparsers.add_parser(
        "eval",
        help="evaluate a trained policy in closed loop; every rollout is recorded as an episode",
        description="Roll a trained policy out in the simulator through the same controller (20 Hz), from seeded "
        "resets: EPISODES rollouts per seed, each recorded under RUN/eval/TASK/seed-S/ (source policy, with the "
        "policy's outputs). Prints the success rate per seed and mean ± std, and writes them as CSV and Markdown "
        "in RUN/eval/.",
    )
    cmd.add_argument(
        "run_dir", type=Path, metavar="RUN", help="a training run directory (its latest checkpoint) or a checkpoint"
    )
    cmd.add_argument("--task", required=True, help="built-in task name or task file")
    cmd.add_argument("--variant", choices=VARIANTS, help="evaluate under a task variant")
    cmd.add_argument("--episodes", type=int, default=50, help="rollouts per seed (default 50)")
    cmd.add_argument("--seeds", type=_seeds, default=(0, 1, 2), help="evaluation seeds (default 0,1,2)")
    cmd.add_argument("--max-steps", type=int, default=400, help="control steps before a rollout fails")
    cmd.add_argument("--json", action="store_true", help="print the result as JSON")
    cmd.set_defaults(run=run_eval)


def run_eval(args: argparse.Namespace) -> int:
    with Progress(console=console, transient=True) as progress:
        bar = progress.add_task(f"evaluating on {args.task}", total=args.episodes * len(args.seeds))
        result = evaluate(args.run_dir, args.task, seeds=args.seeds, episodes=args.episodes, variant=args.variant,
                          max_steps=args.max_steps, progress=lambda n: progress.advance(bar, n))  # fmt: skip
    csv_path, md_path = result.write_tables()
    if args.json:
        print(result.to_json())
        return 0
    rows = [(s.seed, f"{s.success_rate:.0%}", f"{s.successes}/{s.episodes}") for s in result.per_seed]
    rows.append(("mean ± std", f"{result.success_rate:.1%} ± {result.std:.1%}", ""))
    name = args.task + (f" ({args.variant})" if args.variant else "")
    console.print(table(f"{args.run_dir}: {name}", ["seed", "success rate", "successes"], rows, right=["success rate"]))
    console.print(f"rollouts in {args.run_dir / 'eval' / args.task}; tables {csv_path}, {md_path}")
    return 0
