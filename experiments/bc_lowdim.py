"""Low-dimensional BC-RNN-GMM on scripted demonstrations: the success-rate table of issue 6's acceptance 1-2.

For each task: record DEMOS scripted demonstrations through the recorder (unless the
directory already holds them), train ``learn/configs/bc_rnn_lowdim.yaml`` on them, evaluate
SEEDS x EPISODES closed-loop rollouts, and write the table as Markdown
(``experiments/results/bc_lowdim.md`` by default). Everything goes through the ``reel``
commands a user runs, so the table is what they would get.

    python experiments/bc_lowdim.py --tasks pick_place_cube stack_blocks --demos 50 --steps 20000
    python experiments/bc_lowdim.py --tasks kitchen --demos 100            # the flat baseline for BUDS
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REEL = [sys.executable, "-m", "roboreel.cli.main"]


def reel(*args: str, capture: bool = False) -> str:
    done = subprocess.run([*REEL, *args], check=True, text=True, capture_output=capture)
    return done.stdout if capture else ""


def run_task(task: str, args: argparse.Namespace) -> dict:
    demos = args.work / task / "demos"
    have = len(list(demos.glob("*.mcap"))) if demos.exists() else 0
    if have < args.demos:
        reel("record", "--task", task, "--device", "scripted", "--episodes", str(args.demos - have), "--speed", "0",
             "--seed", str(have), "--out", str(demos))  # fmt: skip
    run = args.work / task / f"bc_rnn-{args.steps}"
    start = time.perf_counter()
    reel("train", "--config", str(ROOT / "learn/configs/bc_rnn_lowdim.yaml"), "--set", f"data={demos}",
         "--set", f"out={run}", "--set", f"optim.steps={args.steps}", "--set", f"optim.lr={args.lr}")  # fmt: skip
    trained = time.perf_counter() - start
    seeds = ",".join(str(s) for s in range(args.seeds))
    result = json.loads(reel("eval", str(run), "--task", task, "--episodes", str(args.episodes), "--seeds", seeds,
                             "--json", capture=True))  # fmt: skip
    return {"task": task, "demos": args.demos, "steps": args.steps, "train_s": trained, **result}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--tasks", nargs="+", default=["pick_place_cube", "stack_blocks"])
    parser.add_argument("--demos", type=int, default=50)
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=50, help="rollouts per seed")
    parser.add_argument("--work", type=Path, default=ROOT / "experiments" / "work")
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "bc_lowdim.md")
    args = parser.parse_args(argv)
    rows = [run_task(task, args) for task in args.tasks]
    lines = [
        "| task | demos | steps | train (s) | success per seed | mean ± std |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        per_seed = ", ".join(f"{s['success_rate']:.0%}" for s in r["per_seed"])
        lines.append(f"| {r['task']} | {r['demos']} | {r['steps']} | {r['train_s']:.0f} | {per_seed} | "
                     f"{r['success_rate']:.1%} ± {r['std']:.1%} |")  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
