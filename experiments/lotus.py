"""LOTUS against its lifelong baselines (ER, sequential fine-tuning) and its frozen-library ablation, LIBERO's metrics.

For each suite, ``reel lifelong --suite SUITE --algo lotus,er,sequential,lotus_frozen --seeds
...`` into ``experiments/work/lotus/<suite>`` with the protocol's budget scaled as the flags
say (the same for every algorithm), then the table of FWT / NBT / AUC (mean ± standard error
over the seeds) and LOTUS's skills after each stage, with each stage's size and CPU time, into
``experiments/results/lotus.md``. Runs resume where they stopped (``reel lifelong`` does), so
the script is rerun until every row is measured; the notes under "## Reading" are kept.

The tables are read from ``experiments/results/lotus/``, where each run's small result files
(``results.json``, each stage's ``data.json`` and ``time.json``) are copied from the work folder
and committed: the work folder (demonstrations, checkpoints, rollouts) is not kept in git, and a
machine that loses it loses no measured seed.

    python experiments/lotus.py --suites libero_goal --seeds 0
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from pathlib import Path

from common import ROOT, kept_notes, reel

from roboreel.learn.lifelong.metrics import across_seeds, load_results, metrics, rollout_noise
from roboreel.learn.lifelong.protocol import ALGORITHMS, Protocol
from roboreel.learn.lifelong.run import finished

NOTES = "## Reading"
SEED = Protocol(suite="", algo="lotus")  # the seed's budget, which the flags scale down
SCALED = ("base_demos", "lifelong_demos", "points", "rollouts")
#: the column of what the rollouts alone move the mean AUC by (one standard deviation, training held fixed)
NOISE = "AUC's rollout noise"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--suites", nargs="+", default=["libero_goal", "libero_object", "suite_goal"])
    parser.add_argument("--algos", default=",".join(ALGORITHMS))
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--stages", type=int, default=0, help="stages a run (0: every task of the suite)")
    parser.add_argument("--base-demos", type=int, default=30)
    parser.add_argument("--lifelong-demos", type=int, default=10)
    parser.add_argument("--points", type=int, default=3)
    parser.add_argument("--rollouts", type=int, default=10)
    parser.add_argument("--base-steps", type=int, default=10000)
    parser.add_argument("--lifelong-steps", type=int, default=3000)
    parser.add_argument("--max-steps", type=int, default=600)
    parser.add_argument("--max-steps-factor", type=float, default=1.5,
                        help="a task's rollouts fail after this many times its demonstrations' length")  # fmt: skip
    parser.add_argument("--perturb", default="", metavar="POS,ROT,CORR", help="DART-perturbed demonstrations")
    parser.add_argument("--efficiency", default="15,20,25",
                        help="ER's runs with these demonstrations a lifelong task, beside LOTUS's with "
                        "--lifelong-demos (data efficiency); '' for none")  # fmt: skip
    parser.add_argument("--measure-only", action="store_true", help="write the table from what is there")
    parser.add_argument("--work", type=Path, default=ROOT / "experiments" / "work" / "lotus")
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "lotus.md")
    parser.add_argument("--kept", type=Path, default=ROOT / "experiments" / "results" / "lotus",
                        help="the committed copies of the runs' result files, which the tables are read")  # fmt: skip
    args = parser.parse_args(argv)
    steps = ("base_steps", "lifelong_steps", "max_steps", "max_steps_factor", "stages")
    budget = {name: getattr(args, name) for name in (*SCALED, *steps)}
    budget |= {"perturb": args.perturb} if args.perturb else {}
    flags = [a for name, value in budget.items() for a in (f"--{name.replace('_', '-')}", str(value))]
    sections = []
    for suite in args.suites:
        work = args.work / suite
        more = [int(n) for n in args.efficiency.split(",") if n.strip()]
        if not args.measure_only:
            reel("lifelong", "--suite", suite, "--algo", args.algos, "--seeds", args.seeds, "--out", str(work), *flags)
            shared = ["--demos", str(work / _demos_folder(args.perturb)), "--base-from", str(work)]
            for demos in more:  # the first demonstrations of a task and ER's base stage are the 10-demo run's
                reel("lifelong", "--suite", suite, "--algo", "er", "--seeds", args.seeds,
                     "--out", str(args.work / f"{suite}-er-{demos}-demos"), *flags,
                     "--lifelong-demos", str(demos), *shared)  # fmt: skip
        for folder in (work, *args.work.glob(f"{suite}-*")):  # the suite's runs and its variants' (ER's too)
            keep(folder, args.kept / folder.name)
        sections += section(suite, args.kept / suite, args.algos.split(","))
        if more:
            sections += efficiency(suite, args.kept / suite, args.kept, args.lifelong_demos, more)
        sections += variants(suite, args.kept)
    scale = ", ".join(f"{n.replace('_', ' ')} {budget[n]} (the seed's {getattr(SEED, n)})" for n in SCALED)
    lines = [
        "# LOTUS and its lifelong baselines: LIBERO's FWT, NBT and AUC",
        "",
        f"`python experiments/lotus.py --suites {' '.join(args.suites)} --seeds {args.seeds}{_flag(args)}`: "
        "`reel lifelong` on "
        f"each suite, every algorithm with the same budget, scaled down from the seed's to fit two CPU cores: "
        f"{scale}; {args.base_steps:,} training steps in the base stage and {args.lifelong_steps:,} in each "
        f"later one (the seed: 50 epochs a stage); {_budget(args)}{_noise(args)}. FWT and AUC: higher is "
        "better; NBT (forgetting): lower is better; mean ± standard error over the seeds measured.",
        "",
        *sections,
        *kept_notes(args.out, NOTES),
    ]
    args.out.write_text("\n".join(lines).rstrip() + "\n")
    print(f"wrote {args.out}")
    return 0


def _demos_folder(perturb: str) -> str:
    """The name of the folder ``reel lifelong --perturb PERTURB`` records its demonstrations into."""
    values = tuple(float(v) for v in perturb.split(",")) if perturb else (0.0, 0.0, 0.0)
    return Protocol("", "er", perturb=values).demos_folder()


def _flag(args: argparse.Namespace) -> str:
    return f" --perturb {args.perturb}" if args.perturb else ""


def _noise(args: argparse.Namespace) -> str:
    if not args.perturb:
        return ""
    return f"; the scripted demonstrations DART-perturbed ({args.perturb}: position m, rotation rad, correlation)"


def _budget(args: argparse.Namespace) -> str:
    if args.max_steps_factor:
        return f"a rollout fails after {args.max_steps_factor:g} times the mean length of its task's demonstrations"
    return f"rollouts fail after {args.max_steps} steps"


#: what a run folder's results are, relative to it: the files the tables read, a few kB a run
RESULT_FILES = ("results.json", "stage-*/data.json", "stage-*/time.json")


def keep(folder: Path, kept: Path) -> None:
    """Copies the result files of every run in ``folder`` (``ALGO/seed-S``) to the same place under ``kept`` unless
    ``kept`` holds more of that run (more stages done): a run started again from nothing in a new work folder does
    not overwrite the finished seed it will measure again."""
    for results in folder.glob("*/seed-*/results.json"):
        run = results.parent
        copy = kept / run.relative_to(folder)
        if (copy / "results.json").exists() and _stages(copy / "results.json") > _stages(results):
            continue
        for pattern in RESULT_FILES:
            for source in run.glob(pattern):
                target = copy / source.relative_to(run)
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(source, target)


def _stages(results: Path) -> int:
    return len(json.loads(results.read_text())["stages"])


def section(suite: str, work: Path, algos: list[str]) -> list[str]:
    lines = [f"## {suite}", "", f"| algorithm | FWT | NBT | AUC | seeds | LOTUS's skills after each stage | {NOISE} |",
             "| --- | --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    costs = []
    for algo in algos:
        files = sorted(work.glob(f"{algo}/seed-*/results.json"))
        costs += [(algo, f.parent.name, stage) for f in files for stage in sorted(f.parent.glob("stage-*/data.json"))]
        lines.append(_row(algo, files))
    lines += ["", "Each stage's size and CPU time (training, evaluation):", "",
              "| algorithm | seed | stage | demonstrations trained on | train CPU (s) | evaluation CPU (s) |",
              "| --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    for algo, seed, saved in costs:
        stage = saved.parent
        spent = json.loads((stage / "time.json").read_text()) if (stage / "time.json").exists() else {}
        data = json.loads(saved.read_text())
        number = stage.name.removeprefix("stage-")
        lines.append(f"| {algo} | {seed.removeprefix('seed-')} | {number} | {data['demonstrations']} "
                     f"({data['steps']:,} steps) | "
                     f"{spent.get('train_cpu_s', 0):.0f} | {spent.get('evaluate_cpu_s', 0):.0f} |")  # fmt: skip
    return [*lines, ""]


def _row(label: str, files: list[Path]) -> str:
    """A table row of the finished runs among ``files``: FWT, NBT and AUC across their seeds, the skills LOTUS had
    after each stage; what the unfinished ones measured so far when none is finished."""
    done = [f for f in files if finished(f)]
    if not done:
        return f"| {label} | not measured yet{_partial(files)} | | | 0 | | |"
    summary = across_seeds([metrics(load_results(f)) for f in done])
    sizes = json.loads(done[0].read_text()).get("skills")
    cells = ["-" if summary[k] is None else str(summary[k]) for k in ("fwt", "nbt", "auc")]
    grown = " / ".join(map(str, sizes)) if sizes else "-"
    return f"| {label} | {' | '.join(cells)} | {len(done)} | {grown} | ± {_noise_of_mean(done):.3f} |"


def _noise_of_mean(files: list[Path]) -> float:
    """The rollout noise of the seeds' mean AUC: each run's (``rollout_noise``, its protocol's rollouts) over n."""
    spreads = [rollout_noise(load_results(f), json.loads(f.read_text())["protocol"]["rollouts"])["auc"] for f in files]
    return math.sqrt(sum(v**2 for v in spreads)) / len(spreads)


def variants(suite: str, root: Path) -> list[str]:
    """LOTUS's runs in ``root/<suite>-lotus-<variant>`` beside the table's (another join threshold, the library's
    new skills started from nothing as before 41325b7, the skill decoded from z as before b2c0ffb): each with its
    protocol's join threshold, LOTUS and its frozen ablation a row each."""
    folders = sorted(root.glob(f"{suite}-lotus-*"))
    if not folders:
        return []
    lines = [f"### {suite}: LOTUS's variants", "", f"| variant | FWT | NBT | AUC | seeds | skills after each stage | "
             f"{NOISE} |", "| --- | --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    for folder in folders:
        name = folder.name.removeprefix(f"{suite}-lotus-")
        for algo in ("lotus", "lotus_frozen"):  # a variant of the library or the model has the ablation's run too
            files = sorted(folder.glob(f"{algo}/seed-*/results.json"))
            if files:
                threshold = Protocol(**json.loads(files[0].read_text())["protocol"]).join_threshold
                lines.append(_row(f"{name}: {algo} (join threshold {threshold})", files))
    return [*lines, ""]


def efficiency(suite: str, work: Path, root: Path, lotus_demos: int, demos: list[int]) -> list[str]:
    """ER's AUC with more demonstrations a lifelong task, against LOTUS's with ``lotus_demos``: paired, on the seeds
    every measured row has (a sweep is run on fewer seeds than the table), with each seed's AUC beside."""
    rows = [("lotus", lotus_demos, work), ("er", lotus_demos, work)]
    rows += [("er", n, root / f"{suite}-er-{n}-demos") for n in demos]
    aucs = []  # each row's AUC by seed, of its finished runs
    for algo, _, folder in rows:
        done = [f for f in sorted(folder.glob(f"{algo}/seed-*/results.json")) if finished(f)]
        aucs.append({int(f.parent.name.removeprefix("seed-")): metrics(load_results(f)) for f in done})
    measured = [set(by_seed) for by_seed in aucs if by_seed]
    seeds = sorted(set.intersection(*measured)) if measured else []
    lines = [f"### {suite}: data efficiency (AUC)", "",
             f"| algorithm | demonstrations a lifelong task | AUC, seeds {', '.join(map(str, seeds)) or '-'} (those "
             "every measured row has) | AUC per seed |", "| --- | --- | --- | --- |"]  # fmt: skip
    for (algo, n, _), by_seed in zip(rows, aucs, strict=True):
        paired = [by_seed[s] for s in seeds if s in by_seed]
        auc = str(across_seeds(paired)["auc"]) if paired else "not measured yet"
        each = ", ".join(f"{s}: {m.auc:.2f}" for s, m in sorted(by_seed.items())) or "-"
        lines.append(f"| {algo} | {n} | {auc} | {each} |")
    return [*lines, ""]


def _partial(files: list[Path]) -> str:
    """What the unfinished runs measured so far: their metrics over the stages done (their own S)."""
    parts = []
    for f in files:
        stages = json.loads(f.read_text())["stages"]
        if stages:
            m = metrics(load_results(f))
            nbt = "-" if m.nbt is None else f"{m.nbt:.2f}"
            parts.append(f"{f.parent.name}, stages done {len(stages)}: FWT {m.fwt:.2f}, NBT {nbt}, AUC {m.auc:.2f}")
    return f" ({'; '.join(parts)})" if parts else ""


if __name__ == "__main__":
    sys.exit(main())
