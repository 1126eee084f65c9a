"""``reel lifelong``: tasks learned one stage after another (LIBERO's protocol), and LIBERO's metrics of a run."""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from roboreel.learn.lifelong.metrics import (
    Metrics,
    across_seeds,
    load_results,
    metrics,
    parse_results,
    rollout_noise,
)
from roboreel.learn.lifelong.protocol import ALGORITHMS, Protocol
from roboreel.learn.lifelong.report import Report, heat_map, metric_rows, write_tables
from roboreel.schemas.errors import RoboreelError

from .render import console, print_json, table

_DEFAULTS = Protocol(suite="", algo="lotus")
_PROTOCOL_FLAGS = [
    ("base_tasks", int, "tasks of the base stage"),
    ("base_demos", int, "demonstrations a base task"),
    ("lifelong_demos", int, "demonstrations a lifelong task"),
    ("stages", int, "stages to run (0: every task of the suite)"),
    ("points", int, "checkpoints evaluated a stage, the first before training"),
    ("rollouts", int, "rollouts an evaluation"),
    ("max_steps", int, "control steps before a rollout fails"),
    ("max_steps_factor", float, "> 0: a task's rollouts fail after this many times its demonstrations' mean length"),
    ("base_steps", int, "training steps of the base stage"),
    ("lifelong_steps", int, "training steps of a lifelong stage"),
    ("buffer_steps", int, "ER's replay buffer: steps of demonstrations kept a task"),
    ("join_threshold", float, "LOTUS: the silhouette above which a new segment joins its nearest skill"),
]


def _perturbation(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"{text!r}: POS,ROT,CORR, e.g. 0.003,0.01,0.5 (metres, radians, in [0, 1))")
    return values


_COLUMNS = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
CONFIGS = Path(__file__).resolve().parents[1] / "learn" / "configs"


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    cmd = subparsers.add_parser(
        "lifelong",
        help="lifelong imitation learning: tasks learned stage after stage; LIBERO's FWT / NBT / AUC",
        description="Lifelong imitation learning as LIBERO measures it. `reel lifelong --suite SUITE --algo ALGO "
        "--seeds 0,1,2 --out DIR` runs the protocol: a base stage learns the suite's first tasks together, then "
        "each stage one new task from a few demonstrations; each stage's checkpoints are evaluated on its new "
        "tasks, its best kept and evaluated on every earlier task. The scripted expert records the "
        "demonstrations (DIR/demos, shared by every run; with --perturb DIR/demos-perturbed-...). A run stopped "
        "anywhere, even killed, goes on where it stopped and gives the same numbers. ER and sequential, LOTUS "
        "and lotus_frozen differ only after the base stage: a run copies its twin's finished base stage in DIR "
        "instead of training it again (with --base-from, also a run of another DIR with the same base stage). Writes "
        "DIR/ALGO/seed-S/results.json, a heat map of its success matrix, and DIR/metrics.csv and .md. `reel "
        "lifelong metrics FILE.json` computes forward transfer (FWT), negative backward transfer (NBT: forgetting, "
        "lower is better) and the area under the success curve (AUC) of a results file; `reel lifelong skills RUN` "
        "which skills a LOTUS run's kept models ran on the earlier tasks.",
    )
    cmd.add_argument("--suite", help="the task suite (libero_goal, libero_object, suite_goal, ...)")
    cmd.add_argument("--algo", default="lotus", help=f"one or more of {', '.join(ALGORITHMS)}, comma-separated")
    cmd.add_argument("--seeds", default="0", help="comma-separated seeds, a run each (default 0)")
    cmd.add_argument("--out", type=Path, help="the folder of the runs (and of the demonstrations)")
    cmd.add_argument("--demos", type=Path, metavar="DIR",
                     help="the demonstrations' folder (default: OUT/demos, with --perturb OUT/demos-perturbed-...): "
                     "runs given the same one learn from the same episodes, those it lacks recorded once")  # fmt: skip
    cmd.add_argument("--base-from", type=Path, metavar="OUT",
                     help="another --out whose runs' finished base stages (this seed, this algorithm or its twin) a "
                     "run copies when they trained what it would: a sweep over --lifelong-demos, --lifelong-steps or "
                     "--buffer-steps trains its base stage once (give it the same --demos)")  # fmt: skip
    budget = cmd.add_argument_group("the protocol (defaults: the seed's; scale them down alike for every algorithm)")
    for name, kind, helptext in _PROTOCOL_FLAGS:
        budget.add_argument(f"--{name.replace('_', '-')}", dest=name, type=kind, default=getattr(_DEFAULTS, name),
                            help=f"{helptext} (default %(default)s)")  # fmt: skip
    budget.add_argument(
        "--perturb",
        type=_perturbation,
        default=_DEFAULTS.perturb,
        metavar="POS,ROT,CORR",
        help="DART noise on the scripted demonstrations (reel record --perturb-*), recorded into "
        "DIR/demos-perturbed-POS-ROT-CORR; the low-dim recipe's is 0.003,0.01,0.5 (default: none)",
    )
    cmd.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                     help="override a training setting of every stage, e.g. model.rnn_hidden=128")  # fmt: skip
    cmd.set_defaults(run=run_lifelong, graceful=False)
    sub = cmd.add_subparsers(dest="lifelong_command", metavar="COMMAND")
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
    used = sub.add_parser(
        "skills",
        help="which skills a LOTUS run's kept models ran on the earlier tasks, and how those rollouts ended",
        description="Reads the recorded rollouts of every later stage's kept model on every earlier task of a "
        "LOTUS run (DIR/lotus/seed-S) and splits them into those that ran only the skills open when the task was "
        "learned and those that reached for a skill opened after it (a later task's): where its forgetting comes "
        "from, a skill fine-tuned away or a meta-controller picking another task's skill.",
    )
    used.add_argument("run_dir", type=Path, metavar="RUN", help="the folder of a lotus or lotus_frozen run")
    used.add_argument("--json", action="store_true", help="print every rollout's skills and outcome as JSON")
    used.set_defaults(run=run_skills)


class LifelongError(RoboreelError, ValueError):
    """A ``reel lifelong`` command line that cannot run."""


def run_lifelong(args: argparse.Namespace) -> int:
    from roboreel.control.tasks.registry import suite_members  # the simulator's stack: only when a run starts
    from roboreel.learn.config import TrainConfig
    from roboreel.learn.lifelong.run import LifelongRun, finished, one_scene

    if not args.suite or not args.out:
        raise LifelongError("reel lifelong runs the protocol with --suite SUITE and --out DIR (or: reel lifelong "
                            "metrics FILE.json)")  # fmt: skip
    tasks = suite_members(args.suite)
    if tasks is None:
        raise LifelongError(f"unknown suite {args.suite!r}; see `reel task list`")
    if args.base_from is not None and not args.base_from.is_dir():
        raise LifelongError(f"--base-from {args.base_from}: no such folder; give the --out of the runs whose base "
                            "stage to copy")  # fmt: skip
    algos = [a.strip() for a in args.algo.split(",") if a.strip()]
    seeds = _seeds(args.seeds)
    settings = {name: getattr(args, name) for name, _, _ in _PROTOCOL_FLAGS}
    protocols = [Protocol(args.suite, algo, seed, perturb=args.perturb, **settings) for algo in algos for seed in seeds]
    plan = protocols[0].plan(tasks)
    for protocol in protocols:  # what the runs cannot learn from is refused before anything is recorded
        one_scene(args.suite, plan, TrainConfig.load(_config(protocol), args.overrides).data.obs_keys)
    demos = _demonstrations(args.demos or args.out / protocols[0].demos_folder(), plan, protocols[0])
    for protocol in protocols:
        out = args.out / protocol.key()
        config = _config(protocol)
        console.print(f"[bold]{protocol.algo}, seed {protocol.seed}[/bold]: {len(plan)} stages into {out}")
        with Progress(*_COLUMNS, console=console, transient=True) as progress:
            run = LifelongRun(out, protocol, tasks, demos, config, args.overrides, _report(progress),
                              _bases(protocol, args.out, args.base_from))  # fmt: skip
            results = run.run()
        stages = parse_results(results, str(out / "results.json"))
        heat_map(stages, out / "success.png", f"{args.suite}: {protocol.algo}, seed {protocol.seed}")
        console.print(_task_table(str(out / "results.json"), metrics(stages)))
    runs: dict[str, list[Metrics]] = {}  # every finished run in DIR, this command's and earlier ones'
    sizes: dict[str, list[list[int]]] = {}
    for path in filter(finished, sorted(args.out.glob("*/seed-*/results.json"))):  # a stopped one is no seed
        algo = path.parent.parent.name
        runs.setdefault(algo, []).append(metrics(load_results(path)))
        sizes.setdefault(algo, []).append(json.loads(path.read_text()).get("skills", []))
    rows = metric_rows(runs, sizes)
    csv, md = write_tables(rows, args.out / "metrics")
    console.print(table(f"{args.suite}: mean ± standard error over seeds", ["algorithm", "FWT", "NBT", "AUC",
                        "seeds", "skills after each stage"], rows))  # fmt: skip
    console.print(f"tables: {csv}, {md}; heat maps: {args.out}/*/seed-*/success.png")
    return 0


def _bases(protocol: Protocol, out: Path, base_from: Path | None) -> list[Path]:
    """The runs whose finished base stage ``protocol``'s run may copy, in order: its twin's in ``out``, then this
    algorithm's and its twin's in ``base_from``."""
    bases = [out / replace(protocol, algo=protocol.twin).key()]
    if base_from is not None:
        bases += [base_from / replace(protocol, algo=algo).key() for algo in (protocol.algo, protocol.twin)]
    return bases


def _config(protocol: Protocol) -> Path:
    """The training config of the protocol's algorithm: LOTUS's skills, or the flat baselines' BC-RNN."""
    return CONFIGS / ("lifelong_lotus.yaml" if protocol.hierarchical else "lifelong_bc_rnn.yaml")


def _report(progress: Progress) -> Report:
    """A line printed above the bar for each result; the bar says what is under way and how far it is."""
    bar = progress.add_task("", total=None)

    def work(what: str, done: int, total: int) -> None:
        progress.update(bar, description=what, completed=done, total=total)

    return Report(lambda line: progress.console.print("  " + line), work)


def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise LifelongError(f"--seeds {text!r}: comma-separated integers, e.g. 0,1,2") from None
    if not seeds:
        raise LifelongError("--seeds names no seed")
    return seeds


def _demonstrations(root: Path, plan: list[list[str]], protocol: Protocol) -> dict[str, Path]:
    """A folder per task with the successful demonstrations its stage learns from, the scripted expert recording
    what is missing (seeded: the same demonstrations for every run)."""
    from roboreel.replay.index import scan

    folders = {}
    for s, tasks in enumerate(plan, start=1):
        for task in tasks:
            folder = root / task.replace("/", "__")
            folder.mkdir(parents=True, exist_ok=True)
            if _successes(folder, scan) < protocol.demos(s):  # a folder that holds enough is only read
                with _recording(folder):
                    _record_missing(folder, task, protocol.demos(s), protocol)
            folders[task] = folder
    return folders


@contextlib.contextmanager
def _recording(folder: Path) -> Iterator[None]:
    """Holds ``folder``'s recording lock: commands sharing a demonstrations' folder (--demos) record what it lacks
    once, one after the other, instead of each recording the same seeds beside the other's."""
    with open(folder / ".recording.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def _record_missing(folder: Path, task: str, wanted: int, protocol: Protocol) -> None:
    """Records demonstrations of ``task`` into ``folder`` until it holds ``wanted`` successful ones."""
    from roboreel.replay.index import episodes_in, scan

    tries = 0
    while (have := _successes(folder, scan)) < wanted:
        if tries == 3:
            raise LifelongError(f"the scripted expert recorded {have} successes of {task} in {folder} "
                                f"after three tries; {wanted} are needed")  # fmt: skip
        first = len(episodes_in(folder))
        more = (wanted - have) * 2**tries  # a task the (perturbed) expert often fails gets more tries each time
        console.print(f"recording {more} demonstrations of {task} into {folder}")
        # a process of its own: a stop asked of this command ends it too (in this process, the recorder's
        # own graceful stop would take the signal and leave this loop going on)
        argv = [sys.executable, "-m", "roboreel.cli.main", "record", "--task", task, "--device", "scripted",
                "--episodes", str(more), "--seed", str(first), "--out", str(folder),
                *protocol.record_flags()]  # fmt: skip
        if subprocess.run(argv).returncode != 0:
            raise LifelongError(f"recording demonstrations of {task} into {folder} failed (above)")
        tries += 1


def _successes(folder: Path, scan) -> int:
    index = scan(folder)
    return int(((index["status"] == "ok") & (index["outcome"] == "success")).sum()) if len(index) else 0


def run_metrics(args: argparse.Namespace) -> int:
    files = [load_results(path) for path in args.files]
    runs = [metrics(stages) for stages in files]
    if args.json:
        if len(runs) == 1:
            print_json(runs[0].to_dict())
        else:
            summary = {k: None if s is None else {"mean": s.mean, "stderr": s.stderr, "values": list(s.values)}
                       for k, s in across_seeds(runs).items()}  # fmt: skip
            print_json({**summary, "runs": {str(p): m.to_dict() for p, m in zip(args.files, runs, strict=True)}})
        return 0
    for path, stages, run in zip(args.files, files, runs, strict=True):
        console.print(_task_table(str(path), run))
        rollouts = _rollouts(path)
        if rollouts:
            noise = rollout_noise(stages, rollouts)
            console.print(f"rollout noise ({rollouts} rollouts an evaluation, training held fixed): AUC ± "
                          f"{noise['auc']:.3f}, FWT ± {noise['fwt']:.3f}, NBT ± {_value(noise['nbt'], 3)} "
                          "(one standard deviation: runs closer than it, the rollouts cannot tell apart)")  # fmt: skip
    if len(runs) > 1:
        rows = [(k.upper(), "-" if s is None else str(s)) for k, s in across_seeds(runs).items()]
        console.print(table(f"over {len(runs)} runs (mean ± standard error)", ["metric", "value"], rows))
    return 0


def run_skills(args: argparse.Namespace) -> int:
    from roboreel.learn.lifelong.usage import usage

    found = usage(args.run_dir)
    if args.json:
        print_json([{"stage": u.stage, "task": u.task, "learned": u.learned, "opened": u.opened,
                     "rollouts": [{"success": r.success, "skills": list(r.skills)} for r in u.rollouts]}
                    for u in found])  # fmt: skip
        return 0
    rows = []
    for u in found:
        later, earlier = u.later(), u.earlier_only()
        rows.append((u.stage, u.task, u.learned, _successes_of(u.rollouts), f"{len(later)}", _successes_of(later),
                     _successes_of(earlier)))  # fmt: skip
    later = [r for u in found for r in u.later()]
    earlier = [r for u in found for r in u.earlier_only()]
    every = [r for u in found for r in u.rollouts]
    rows.append(("all", "", "", _successes_of(every), f"{len(later)}", _successes_of(later), _successes_of(earlier)))
    columns = ["stage", "earlier task", "learned in", "succeeded", "ran a later skill", "of those succeeded",
               "the others succeeded"]  # fmt: skip
    console.print(table(f"{args.run_dir}: the kept models' rollouts of earlier tasks", columns, rows))
    return 0


def _successes_of(rollouts) -> str:
    if not rollouts:
        return "-"
    won = sum(r.success for r in rollouts)
    return f"{won}/{len(rollouts)} ({won / len(rollouts):.0%})"


def _task_table(title: str, run: Metrics):
    rows = [(name, f"{t.fwt:.2f}", _value(t.nbt), f"{t.auc:.2f}") for name, t in run.tasks.items()]
    rows.append(("all tasks", f"{run.fwt:.2f}", _value(run.nbt), f"{run.auc:.2f}"))
    return table(title, ["task", "FWT", "NBT", "AUC"], rows, right=("FWT", "NBT", "AUC"))


def _value(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _rollouts(path: Path) -> int | None:
    """The rollouts an evaluation of the run took, when its results file holds its protocol (``reel lifelong``'s)."""
    rollouts = json.loads(Path(path).read_text()).get("protocol", {}).get("rollouts")
    return rollouts if isinstance(rollouts, int) and not isinstance(rollouts, bool) and rollouts > 0 else None
