"""``reel eval``: closed-loop rollouts of a trained policy, each recorded as an episode; success per seed."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.progress import Progress

from roboreel.control.tasks.registry import SUITE_NAMES, suite_members
from roboreel.control.tasks.variants import VARIANTS
from roboreel.learn.evaluate import Evaluation, SuiteEvaluation, evaluate, evaluate_suite

from .node_cmd import add_zenoh_arguments
from .render import console, table
from .task_cmd import add_libero_option


def _seeds(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(s) for s in text.split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"seeds are integers separated by commas, e.g. 0,1,2 ({exc})") from exc


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    cmd = subparsers.add_parser(
        "eval",
        help="evaluate a trained policy in closed loop; every rollout is recorded as an episode",
        description="Roll a trained policy out through the robot loop every run uses: a robot node (in this process, "
        "or with --robot-remote a `reel robot` reached through the router) in lock-step with the policy running "
        "as a node, from seeded resets: EPISODES rollouts per seed, each recorded under RUN/eval/TASK/seed-S/ "
        "(source policy, with the policy's outputs). Prints the success rate per seed and mean ± std, and writes "
        "them as CSV and Markdown in RUN/eval/. A suite (--task suite_goal) evaluates each of its tasks and "
        "writes the per-task table too.",
    )
    cmd.add_argument("run_dir", type=Path, metavar="RUN",
                     help="a training run (the checkpoint its selection rollouts chose, else its latest) or a "
                     "checkpoint")  # fmt: skip
    cmd.add_argument("--task", required=True, help=f"task name, task file, or suite ({', '.join(SUITE_NAMES)})")
    add_libero_option(cmd)
    cmd.add_argument("--variant", choices=VARIANTS, help="evaluate under a task variant")
    cmd.add_argument("--episodes", type=int, default=50, help="rollouts per seed (default 50)")
    cmd.add_argument("--seeds", type=_seeds, default=(0, 1, 2), help="evaluation seeds (default 0,1,2)")
    cmd.add_argument("--max-steps", type=int, default=400, help="control steps before a rollout fails")
    cmd.add_argument("--json", action="store_true", help="print the result as JSON")
    cmd.add_argument(
        "--robot-remote",
        action="store_true",
        help="evaluate against a `reel robot --task TASK` node running elsewhere (through the router)",
    )
    add_zenoh_arguments(cmd)
    cmd.set_defaults(run=run_eval, graceful=True)


def run_eval(args: argparse.Namespace) -> int:
    members = suite_members(args.task)
    tasks = len(members or [args.task])
    options = {"seeds": args.seeds, "episodes": args.episodes, "variant": args.variant, "max_steps": args.max_steps,
               "remote": args.robot_remote, "router": args.router, "zenoh_config": args.zenoh_config,
               "stop": args.stop}  # fmt: skip
    with Progress(console=console, transient=True) as progress:
        bar = progress.add_task(f"evaluating on {args.task}", total=args.episodes * len(args.seeds) * tasks)
        options["progress"] = lambda n: progress.advance(bar, n)
        if members is not None:
            result: Evaluation | SuiteEvaluation = evaluate_suite(args.run_dir, args.task, **options)
        else:
            result = evaluate(args.run_dir, args.task, **options)
    csv_path, md_path = result.write_tables()
    if args.json:
        print(result.to_json())
        return 0
    if isinstance(result, SuiteEvaluation):
        rows = [(t.task, f"{t.success_rate:.1%} ± {t.std:.1%}") for t in result.tasks]
        rows.append(("mean over tasks", f"{result.success_rate:.1%}"))
        console.print(table(f"{args.run_dir}: {args.task}", ["task", "success rate"], rows, right=["success rate"]))
    else:
        rows = [(s.seed, f"{s.success_rate:.0%}", f"{s.successes}/{s.episodes}") for s in result.per_seed]
        rows.append(("mean ± std", f"{result.success_rate:.1%} ± {result.std:.1%}", ""))
        name = args.task + (f" ({args.variant})" if args.variant else "")
        columns = ["seed", "success rate", "successes"]
        console.print(table(f"{args.run_dir}: {name}", columns, rows, right=["success rate"]))
        if failures := result.failure_table():
            console.print(table("why the failed rollouts failed", ["reason", "rollouts"], failures, right=["rollouts"]))
        if skills := result.skill_table():
            rollouts = sum(s.episodes for s in result.per_seed)
            columns = ["skill", "rollouts ran it", "failed in it"]
            console.print(table(f"skill by skill, over {rollouts} rollouts", columns, skills, right=columns))
    console.print(f"rollouts in {args.run_dir / 'eval' / args.task}; tables {csv_path}, {md_path}")
    if args.stop.is_set():
        console.print(f"{args.stop.reason}: the rates above count only the rollouts done before it")
    return 0
