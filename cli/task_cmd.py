"""``reel task``: list, show and check tasks, and measure the scripted experts."""

from __future__ import annotations

import argparse
import os
from dataclasses import asdict

from rich.progress import Progress

from roboreel.control.tasks import libero
from roboreel.control.tasks.builtin import BUILTIN, SUITES
from roboreel.control.tasks.registry import SUITE_NAMES, get_task, suite_members
from roboreel.control.tasks.spec import TaskSpecError
from roboreel.control.tasks.variants import VARIANTS

from .render import console, print_json, table


class _LiberoFolder(argparse.Action):
    """``--libero DIR`` sets ``ROBOREEL_LIBERO`` as it is parsed, so every lookup (worker processes too) sees it."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        os.environ[libero.ENV_VAR] = str(values)
        setattr(namespace, self.dest, values)


def add_libero_option(parser: argparse.ArgumentParser) -> None:
    """``--libero DIR``: where LIBERO's task files are, for a command that takes a task or a suite."""
    parser.add_argument(
        "--libero",
        metavar="DIR",
        action=_LiberoFolder,
        help=f"a LIBERO checkout or its bddl_files folder (default: ${libero.ENV_VAR}, else the `libero` package)",
    )


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    task = subparsers.add_parser(
        "task",
        help="list, show and check tasks; measure scripted experts",
        description="Built-in tasks, LIBERO BDDL files and our YAML/TOML task files.",
    )
    sub = task.add_subparsers(dest="task_command", metavar="COMMAND", required=True)
    ls = sub.add_parser("list", help="the built-in tasks and suites, or one suite's tasks")
    ls.add_argument("--suite", choices=SUITE_NAMES, help="list this suite's tasks, in its order")
    ls.add_argument("--json", action="store_true")
    add_libero_option(ls)
    ls.set_defaults(run=run_list)
    show = sub.add_parser(
        "show",
        help="a task's objects, regions, init and goal predicates",
        description="Show a built-in task, or load a .bddl/.yaml/.toml file and show it.",
    )
    show.add_argument("task", help="built-in or LIBERO task name (libero_goal/...) or task file")
    show.add_argument("--json", action="store_true")
    add_libero_option(show)
    show.set_defaults(run=run_show)
    check = sub.add_parser(
        "check",
        help="reset a task under many seeds and report every predicate",
        description="Reset the task SEEDS times; print each init predicate's truth and each goal "
        "predicate's value. Exits 1 if an init predicate is false after any reset.",
    )
    check.add_argument("task", help="built-in or LIBERO task name, suite name (all its tasks) or task file")
    add_libero_option(check)
    check.add_argument("--seeds", type=int, default=20)
    check.add_argument("--variant", choices=VARIANTS)
    check.add_argument("--json", action="store_true")
    check.set_defaults(run=run_check)
    expert = sub.add_parser(
        "expert-check",
        help="run the scripted expert over many seeds; print its success rate",
        description="Run the task's scripted expert from SEEDS seeded resets and print each "
        "outcome and the success rate. Exits 1 below --min-rate.",
    )
    expert.add_argument("task", help="built-in or LIBERO task name, suite name (all its tasks) or task file")
    add_libero_option(expert)
    expert.add_argument("--seeds", type=int, default=100)
    expert.add_argument("--jobs", type=int, default=1, help="worker processes")
    expert.add_argument("--min-rate", type=float, default=0.95)
    expert.add_argument("--json", action="store_true")
    expert.set_defaults(run=run_expert_check)


def run_list(args: argparse.Namespace) -> int:
    if args.suite:
        return _list_suite(args.suite, args.json)
    specs = {name: make() for name, make in BUILTIN.items()}
    if args.json:
        print_json({"tasks": {n: s.language for n, s in specs.items()}, "suites": SUITES})
        return 0
    console.print(
        table(
            "built-in tasks",
            ["task", "instruction", "objects", "goal"],
            [(n, s.language, len(s.objects), " & ".join(map(str, s.goal))) for n, s in specs.items()],
        )
    )
    for suite, names in SUITES.items():
        console.print(f"suite [bold]{suite}[/]: {len(names)} tasks sharing one scene")
    console.print(f"LIBERO's suites (`reel task list --suite NAME`): {', '.join(libero.SUITES)}")
    return 0


def _list_suite(suite: str, as_json: bool) -> int:
    names = suite_members(suite) or []
    specs = [get_task(name) for name in names]
    if as_json:
        print_json({"suite": suite, "tasks": {s.name: s.language for s in specs}})
        return 0
    rows = [(index, s.name, s.language) for index, s in enumerate(specs)]
    console.print(table(f"{suite}: {len(specs)} tasks", ["#", "task", "instruction"], rows))
    return 0


def run_show(args: argparse.Namespace) -> int:
    spec = get_task(args.task)
    if args.json:
        from roboreel.control.tasks.loader import task_to_dict

        print_json(task_to_dict(spec))
        return 0
    console.print(f"[bold]{spec.name}[/]  ({spec.source})\n{spec.language}")
    console.print(
        table(
            "fixtures and objects",
            ["name", "category", "kind"],
            [(e.name, e.category, "fixture") for e in spec.fixtures]
            + [(e.name, e.category, "object") for e in spec.objects],
        )
    )
    console.print(
        table(
            "regions",
            ["region", "target", "ranges (x0 y0 x1 y1)", "yaw"],
            [
                (
                    r.name,
                    r.target,
                    " ".join(str(list(b)) for b in r.ranges) or "defined by target",
                    " ".join(str(list(y)) for y in r.yaw_ranges),
                )
                for r in spec.regions
            ],
        )
    )
    console.print(
        table(
            "predicates",
            ["when", "predicate"],
            [("init", str(p)) for p in spec.init]
            + [("goal", str(p)) for p in spec.goal]
            + [("expert plan", str(p)) for p in spec.plan],
        )
    )
    return 0


def run_check(args: argparse.Namespace) -> int:
    from roboreel.control.task_check import check_task  # MuJoCo: only when a task is reset

    if (members := suite_members(args.task)) is not None:
        return _check_suite(args, members)
    spec = get_task(args.task)
    with Progress(console=console, transient=True) as progress:
        bar = progress.add_task(f"resetting {spec.name}", total=args.seeds)
        check = check_task(spec, args.seeds, args.variant, on_reset=lambda: progress.advance(bar))
    status = 1 if check.init_failures else 0
    if args.json:
        resets = [asdict(r) for r in check.resets]
        print_json({"task": spec.name, "seeds": args.seeds, "init_failures": check.init_failures, "resets": resets})
        return status
    first = check.resets[0] if check.resets else None
    predicates = [*first.init, *first.goal] if first else []
    console.print(
        table(
            f"{spec.name}: {args.seeds} resets",
            ["seed", *predicates],
            [(r.seed, *("yes" if v else "NO" for v in (*r.init.values(), *r.goal.values()))) for r in check.resets],
        )
    )
    failures = check.init_failures
    verdict = (
        "[green]all init predicates held[/]" if not failures else f"[red]{failures} resets broke an init predicate[/]"
    )
    console.print(f"{spec.name}: {verdict} (init columns first, then goal)")
    return status


def _check_suite(args: argparse.Namespace, names: list[str]) -> int:
    """Every task of a suite under ``--seeds``: one row per task, and a task that cannot load or reset says why."""
    from roboreel.control.task_check import check_task

    rows: list[tuple[str, int, str]] = []
    with Progress(console=console, transient=True) as progress:
        bar = progress.add_task(f"resetting {args.task}", total=len(names) * args.seeds)
        for name in names:
            try:
                check = check_task(get_task(name), args.seeds, args.variant, on_reset=lambda: progress.advance(bar))
                broken = sorted({p for r in check.resets for p, held in r.init.items() if not held})
                rows.append((name, check.init_failures, ", ".join(broken)))
            except TaskSpecError as error:  # a layout with no room, a category we lack: this task fails, not all
                rows.append((name, args.seeds, str(error)))
    failed = [row for row in rows if row[1]]
    if args.json:
        print_json(
            {
                "suite": args.task,
                "seeds": args.seeds,
                "tasks": [dict(zip(("task", "init_failures", "why"), r, strict=True)) for r in rows],
            }
        )
        return 1 if failed else 0
    console.print(table(f"{args.task}: {args.seeds} resets per task", ["task", "failed resets", "why"], rows))
    verdict = "[green]all init predicates held[/]" if not failed else f"[red]{len(failed)} tasks failed[/]"
    console.print(f"{args.task}: {len(rows) - len(failed)}/{len(rows)} tasks passed; {verdict}")
    return 1 if failed else 0


def run_expert_check(args: argparse.Namespace) -> int:
    from roboreel.control.experts.check import check_expert  # MuJoCo and PLACO: only when the expert runs

    tasks = suite_members(args.task) or [args.task]
    with Progress(console=console, transient=True) as progress:
        bar = progress.add_task(f"expert on {args.task}", total=len(tasks) * args.seeds)
        check = check_expert(args.task, args.seeds, args.jobs, on_runs=lambda n: progress.advance(bar, n))
    rates = {t: check.success_rate(t) for t in check.tasks}
    status = 0 if check.worst_rate >= args.min_rate else 1
    if args.json:
        results = [asdict(r) for r in check.runs]
        print_json({"task": args.task, "seeds": args.seeds, "success_rate": rates, "results": results})
        return status
    if failures := check.failures():
        console.print(
            table(
                "failed episodes",
                ["task", "seed", "steps", "why"],
                [(r.task, r.seed, r.steps, r.failure) for r in failures],
            )
        )
    console.print(
        table(
            f"scripted expert, {args.seeds} seeds",
            ["task", "success rate", "mean steps"],
            [(t, f"{rates[t]:.0%}", round(check.mean_steps(t))) for t in check.tasks],
            right=["success rate", "mean steps"],
        )
    )
    verdict = "[green]PASS[/]" if not status else "[red]below[/]"
    console.print(f"success rate {check.worst_rate:.0%} (worst task) {verdict} the {args.min_rate:.0%} target")
    return status
