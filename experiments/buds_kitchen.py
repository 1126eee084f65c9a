"""BUDS on the five-step kitchen task: skill discovery against the scripted expert's phases, and the policies.

Records the scripted expert's demonstrations of ``kitchen`` at the default speed (unless the
work folder holds enough; each writes its phases beside it), then runs ``reel discover``
with ``learn/configs/buds_kitchen.yaml`` as shipped, with the change-point baseline
(``discovery.segmenter=changepoint``) and for each fixed number of skills K, and tabulates
the adjusted Rand index of each against the expert's phases. Then it trains, with the same
budget on the same demonstrations, the flat BC-RNN (``bc_rnn_lowdim.yaml``) and HBC on the
expert's phases (``hbc_kitchen.yaml``), and evaluates each with ``reel eval`` (seeds x
rollouts). Everything goes to ``experiments/results/buds_kitchen.md``. A discovery run is
reused when its sidecars are there (its id is a hash of its settings and the episodes), a
trained run when it finished, so a stopped run resumes.

    python experiments/buds_kitchen.py --demos 100
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from common import ROOT, reel

from roboreel.replay.index import episodes_in

CONFIG = ROOT / "learn" / "configs" / "buds_kitchen.yaml"
KS = (1, 3, 6, 9, 11)
#: The heading of the notes under the tables (what the numbers say), which a rerun keeps.
NOTES = "## Reading"


def record(demos: Path, wanted: int, perturb: str = "") -> None:
    """Record what ``demos`` lacks of ``wanted`` demonstrations; ``perturb`` (POS,ROT,CORR): DART-perturbed."""
    have = len(episodes_in(demos)) if demos.exists() else 0
    noise = []
    if perturb:
        position, rotation, correlation = perturb.split(",")
        noise = ["--perturb-position", position, "--perturb-rotation", rotation, "--perturb-correlation", correlation]
    if have < wanted:
        reel("record", "--task", "kitchen", "--device", "scripted", "--episodes", str(wanted - have),
             "--seed", str(have), "--out", str(demos), *noise)  # fmt: skip


def discovered(demos: Path, settings: list[str], work: Path) -> dict:
    """``reel discover --json`` with ``settings``, saved in ``work`` under its run id (reused when there)."""
    key = work / ("discover-" + "-".join(s.replace("discovery.", "").replace("=", "") for s in settings or ["default"]))
    saved = key.with_suffix(".json")
    if saved.exists():
        answer = json.loads(saved.read_text())
        if all(Path(p).exists() for p in answer["sidecars"]):
            return answer
    overrides = [a for s in settings for a in ("--set", s)]
    answer = json.loads(reel("discover", str(demos), "--config", str(CONFIG), *overrides, "--json", capture=True))
    saved.write_text(json.dumps(answer))
    return answer


def policy(name: str, config: str, demos: Path, args: argparse.Namespace) -> dict:
    """Train ``config`` on ``demos`` (unless a finished run is there) and evaluate it: ``reel eval --json``."""
    run = args.work / name
    settings = [f"data={demos}", f"out={run}", f"optim.steps={args.steps}", "rollout.task=kitchen",
                f"rollout.max_steps={args.max_steps}", "rollout.every=2000", "rollout.start=2000",
                "rollout.episodes=10"]  # fmt: skip
    timing = run / "experiment.json"
    if not ((run / "latest").exists() and (run / "latest").read_text().strip() == f"step-{args.steps}"
            and timing.exists()):  # fmt: skip
        start = time.perf_counter()
        overrides = [a for setting in settings for a in ("--set", setting)]
        reel("train", "--config", str(ROOT / "learn" / "configs" / config), *overrides)
        timing.write_text(json.dumps({"train_s": time.perf_counter() - start}) + "\n")
    seeds = ",".join(str(s) for s in range(args.seeds))
    evaluated = run / f"experiment-eval-{args.seeds}x{args.episodes}-{args.max_steps}.json"  # kept: a rerun resumes
    if not evaluated.exists() or evaluated.stat().st_mtime < timing.stat().st_mtime:
        evaluated.write_text(reel("eval", str(run), "--task", "kitchen", "--episodes", str(args.episodes), "--seeds",
                                  seeds, "--max-steps", str(args.max_steps), "--json", capture=True))  # fmt: skip
    return {"train_s": json.loads(timing.read_text())["train_s"], **json.loads(evaluated.read_text())}


def policy_row(name: str, demonstrations: str, result: dict) -> str:
    per_seed = ", ".join(f"{s['success_rate']:.0%}" for s in result["per_seed"])
    return (f"| {name} | {demonstrations} | {result['train_s']:.0f} | {per_seed} | **{result['success_rate']:.1%} ± "
            f"{result['std']:.1%}** |")  # fmt: skip


def row(name: str, answer: dict) -> str:
    demonstrations = answer["demonstrations"].values()
    segments = sum(len(d["segments"]) for d in demonstrations) / len(demonstrations)
    ari = f"{answer['ari_mean']:.3f} ± {answer['ari_std']:.3f}" if answer["ari"] else "-"
    return f"| {name} | {answer['skills']} | {segments:.1f} | {ari} | `{answer['run_id']}` |"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--demos", type=int, default=100)
    parser.add_argument("--steps", type=int, default=6000, help="training steps of every policy (the same budget)")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=20, help="rollouts per seed")
    parser.add_argument("--max-steps", type=int, default=1500, help="control steps before a rollout fails (the "
                        "expert takes about 1,050)")  # fmt: skip
    parser.add_argument("--perturb", default="", metavar="POS,ROT,CORR",
                        help="also train and evaluate the policies on DART-perturbed demonstrations (`reel record "
                             "--perturb-*`: noise std in m and rad, its correlation), recorded to a folder of its own")
    parser.add_argument("--work", type=Path, default=ROOT / "experiments" / "work" / "buds_kitchen")
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "buds_kitchen.md")
    args = parser.parse_args(argv)
    demos = args.work / "demos"
    args.work.mkdir(parents=True, exist_ok=True)
    record(demos, args.demos)
    runs = [("BUDS (agglomeration), at most 8 skills: the shipped config", []),
            ("change points (`ruptures`), at most 8 skills", ["discovery.segmenter=changepoint"])]  # fmt: skip
    runs += [(f"BUDS, K = {k} skills", [f"discovery.skills={k}"]) for k in KS]
    text = args.out.read_text() if args.out.exists() else ""
    notes = text[text.index(NOTES):].splitlines() if NOTES in text else []
    lines = [
        "# BUDS on the kitchen task: skills found against the expert's phases",
        "",
        f"`python experiments/buds_kitchen.py --demos {args.demos}`: {args.demos} scripted demonstrations of `kitchen` "
        "(stove on, pot on the stove, butter in the pot, pot to the serving area, stove off) at the default speed, "
        "each with the expert's phases beside it (one per step of its plan); `reel discover DEMOS --config "
        "learn/configs/buds_kitchen.yaml [--set ...]`. ARI: the adjusted Rand index of the discovered segments "
        "against the expert's phases, per demonstration, mean ± std (1: the same boundaries).",
        "",
        "## Segmentation",
        "",
        "| discovery | skills found | segments a demonstration | ARI | run |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name, settings in runs:
        lines.append(row(name, discovered(demos, settings, args.work)))
        args.out.write_text("\n".join([*lines, "", *notes]) + "\n")
    lines += ["", "## Policies", "",
              f"Each trained for {args.steps:,} steps on the same demonstrations (the successful ones), the checkpoint "
              f"chosen by 10 selection rollouts every 2,000 steps, then `reel eval --seeds 0..{args.seeds - 1} "
              f"--episodes {args.episodes} --max-steps {args.max_steps}`.", "",
              "| policy | demonstrations | train (s) | success per seed | mean ± std |",
              "| --- | --- | --- | --- | --- |"]  # fmt: skip
    sets = [("", demos, "clean")]
    if args.perturb:
        perturbed = args.work / f"demos-perturbed-{args.perturb.replace(',', '-')}"
        record(perturbed, args.demos, args.perturb)
        sets.append(("-perturbed", perturbed, f"DART-perturbed ({args.perturb})"))
    for suffix, folder, described in sets:
        for name, label, config in (("bc_rnn", "flat BC-RNN (`bc_rnn_lowdim.yaml`)", "bc_rnn_lowdim.yaml"),
                                    ("hbc_expert", "HBC on the expert's phases (`hbc_kitchen.yaml`)",
                                     "hbc_kitchen.yaml")):  # fmt: skip
            lines.append(policy_row(label, described, policy(name + suffix, config, folder, args)))
            args.out.write_text("\n".join([*lines, "", *notes]) + "\n")
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
