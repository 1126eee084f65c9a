"""BUDS on the multitask kitchen: skills shared by three goals from three layouts, Train(Multi) against Train(Single).

Records the scripted expert's demonstrations of every task of ``suite_kitchen`` (three goals,
``serve``, ``cook`` and ``plate``, each from three layouts of the pot and the butter) at the
default speed, DART-perturbed with ``--perturb`` as the shipped low-dim recipe's data. Then,
as the dissertation compares them:

- **Train(Multi)**: ``reel discover`` over all nine folders at once (one partition, so the
  goals share their skills) and one BUDS run on all of them, which keeps a meta-controller
  per goal (its instruction) over the shared skills;
- **Train(Single)**: for each goal, discovery and BUDS on that goal's three folders alone.

Each policy is evaluated with ``reel eval`` on every task it was trained for (seeds x
rollouts), and the table says, per task, Train(Single) beside Train(Multi). Everything goes
to ``experiments/results/buds_multitask.md``; discoveries, runs and evaluations are reused
when there, so a stopped run resumes.

    python experiments/buds_multitask.py --demos 30 --perturb 0.003,0.01,0.5
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from buds_kitchen import discovered, evaluated, measured, record, trained
from common import ROOT, kept_notes

from roboreel.control.tasks.builtin import KITCHEN_GOALS, KITCHEN_LAYOUTS

#: The heading of the notes under the table (what the numbers say), which a rerun keeps.
NOTES = "## Reading"


def rate(result: dict | None) -> str:
    return "not measured yet" if result is None else f"{result['success_rate']:.1%} ± {result['std']:.1%}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--demos", type=int, default=30, help="demonstrations a task (nine tasks)")
    parser.add_argument("--steps", type=int, default=20000, help="training steps of every policy (the same budget)")
    parser.add_argument("--select-every", type=int, default=5000, help="steps between selection rollouts")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=10, help="rollouts per seed and task")
    parser.add_argument("--max-steps", type=int, default=1500, help="control steps before a rollout fails")
    parser.add_argument("--perturb", default="", metavar="POS,ROT,CORR", help="DART-perturbed demonstrations")
    parser.add_argument("--only", choices=("multi", "single"), help="train and evaluate only one of the two")
    parser.add_argument("--work", type=Path, default=ROOT / "experiments" / "work" / "buds_multitask")
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "buds_multitask.md")
    args = parser.parse_args(argv)
    suffix = "-perturbed-" + args.perturb.replace(",", "-") if args.perturb else ""
    folders = {(g, la): args.work / f"demos{suffix}" / f"{g}_{la}" for g in KITCHEN_GOALS for la in KITCHEN_LAYOUTS}
    for (goal, layout), folder in folders.items():
        record(folder, args.demos, args.perturb, task=f"suite_kitchen/{goal}_{layout}")
    # selection rollouts: 3 on each task a run trains on (nine for Train(Multi))
    select = ("rollout.task=", "rollout.episodes=3")
    runs: dict[str, tuple[Path, list[Path]]] = {"multi": (args.work / "runs" / "multi", list(folders.values()))}
    for goal in KITCHEN_GOALS:
        runs[goal] = (args.work / "runs" / f"single-{goal}", [f for (g, _), f in folders.items() if g == goal])
    results: dict[tuple[str, str], dict | None] = {}
    for key, (run, data) in runs.items():
        wanted = args.only is None or args.only == ("multi" if key == "multi" else "single")
        found = discovered(data, [], args.work, run=wanted)
        tasks = [f"suite_kitchen/{g}_{la}" for (g, la) in folders if key in ("multi", g)]
        if found is not None and wanted:
            trained(run, "buds_kitchen.yaml", data, args, (*select, f"data.skills={found['run_id']}"))
        ready = found is not None and wanted
        for task in tasks:
            results[key, task] = evaluated(run, args, task) if ready else measured(run, args, task)
    notes = kept_notes(args.out, NOTES)
    flags = f" --perturb {args.perturb}" if args.perturb else ""
    lines = [
        "# BUDS on the multitask kitchen: Train(Multi) against Train(Single)",
        "",
        f"`python experiments/buds_multitask.py --demos {args.demos}{flags}`: {args.demos} scripted demonstrations a "
        "task of `suite_kitchen` (three goals from three layouts) at the default speed; `buds_kitchen.yaml` trained "
        f"{args.steps:,} steps on the segments `reel discover` found over every goal's folders (Train(Multi): one "
        "run, a meta-controller per goal) or over one goal's (Train(Single): a run a goal); `reel eval --seeds "
        f"0..{args.seeds - 1} --episodes {args.episodes} --max-steps {args.max_steps}` on each task.",
        "",
        "| task | Train(Single) | Train(Multi) |",
        "| --- | --- | --- |",
    ]
    for goal, layout in folders:
        task = f"suite_kitchen/{goal}_{layout}"
        lines.append(f"| `{task}` | {rate(results[goal, task])} | {rate(results['multi', task])} |")
    args.out.write_text("\n".join([*lines, "", *notes]) + "\n")
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
