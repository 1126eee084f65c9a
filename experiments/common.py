"""What the experiment scripts share: the ``reel`` commands a user runs, one task at a time, and the result table.

Each experiment records scripted demonstrations through the recorder (unless the directory
already holds enough), trains a config from ``learn/configs/`` on them and evaluates seeds x
episodes closed-loop rollouts, every step through the ``reel`` CLI, so a table is what a user
would get by typing the same commands. A finished run is reused only when it was trained with
the very settings this experiment would train with (wherever its directory is now).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from roboreel.learn.config import TrainConfig
from roboreel.replay.index import episodes_in

ROOT = Path(__file__).resolve().parents[1]
REEL = [sys.executable, "-m", "roboreel.cli.main"]
TIMING = "experiment.json"  # a run's training time, written by the experiment that trained it


def kept_notes(out: Path, heading: str) -> list[str]:
    """The notes under ``heading`` in the result file ``out`` (what the numbers say, written by hand), which a rerun
    writing the tables again keeps."""
    text = out.read_text() if out.exists() else ""
    return text[text.index(heading) :].splitlines() if heading in text else []


def reel(*args: str, capture: bool = False) -> str:
    done = subprocess.run([*REEL, *args], check=True, text=True, capture_output=capture)
    return done.stdout if capture else ""


def add_arguments(parser: argparse.ArgumentParser, *, tasks: list[str], demos: int, steps: int, lr: float,
                  out: str) -> None:  # fmt: skip
    parser.add_argument("--tasks", nargs="+", default=tasks)
    parser.add_argument("--demos", type=int, default=demos)
    parser.add_argument("--steps", type=int, default=steps)
    parser.add_argument("--lr", type=float, default=lr)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=50, help="rollouts per seed")
    parser.add_argument("--max-steps", type=int, default=400, help="control steps before a rollout fails")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="more training settings")
    parser.add_argument("--perturb", default="", metavar="POS,ROT,CORR",
                        help="record perturbed demonstrations (DART, `reel record --perturb-*`): noise std in m and "
                             "rad, and its correlation; the demonstrations go to a folder of their own")  # fmt: skip
    parser.add_argument("--work", type=Path, default=ROOT / "experiments" / "work")
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / out)


def run_task(task: str, config: str, args: argparse.Namespace, record: list[str] = (), name: str = "run") -> dict:
    """Record (what is missing), train ``config`` and evaluate it on ``task``; the row of the result table."""
    demos = args.work / task / ("demos" + (f"-perturbed-{args.perturb.replace(',', '-')}" if args.perturb else ""))
    if args.perturb:
        position, rotation, correlation = args.perturb.split(",")
        record = [*record, "--perturb-position", position, "--perturb-rotation", rotation,
                  "--perturb-correlation", correlation]  # fmt: skip
    have = len(episodes_in(demos)) if demos.exists() else 0
    if have < args.demos:
        # at the default speed: the robot steps in lock-step with the expert, as fast as both go
        reel("record", "--task", task, "--device", "scripted", "--episodes", str(args.demos - have),
             "--seed", str(have), "--out", str(demos), *record)  # fmt: skip
    run = args.work / task / f"{name}-{args.steps}{demos.name.removeprefix('demos')}"
    settings = [f"data={demos}", f"out={run}", f"optim.steps={args.steps}", f"optim.lr={args.lr}", *args.set]
    path = ROOT / "learn" / "configs" / config
    trained = _trained(run, TrainConfig.load(path, settings))
    if trained is None:  # a finished run of the same settings is reused, like the demonstrations
        start = time.perf_counter()
        overrides = [a for setting in settings for a in ("--set", setting)]
        reel("train", "--config", str(path), *overrides)
        trained = time.perf_counter() - start
        (run / TIMING).write_text(json.dumps({"train_s": trained}) + "\n")
    seeds = ",".join(str(s) for s in range(args.seeds))
    result = json.loads(reel("eval", str(run), "--task", task, "--episodes", str(args.episodes), "--seeds", seeds,
                             "--max-steps", str(args.max_steps), "--json", capture=True))  # fmt: skip
    return {"task": task, "demos": args.demos, "steps": args.steps, "train_s": trained, **result}


def _trained(run: Path, config: TrainConfig) -> float | None:
    """The training time of the finished run in ``run`` if it was trained as ``config``, else None."""
    latest, written = run / "latest", run / "config.json"
    finished = latest.exists() and latest.read_text().strip() == f"step-{config.optim.steps}"
    if not finished or not written.exists() or not (run / TIMING).exists():
        return None
    if _recipe(json.loads(written.read_text())) != _recipe(json.loads(config.to_json())):
        return None
    return float(json.loads((run / TIMING).read_text())["train_s"])


def _recipe(config: dict) -> dict:
    """A run's settings without where it was written: a run moved to another directory is the same run."""
    return {key: value for key, value in json.loads(TrainConfig.from_dict(config).to_json()).items() if key != "out"}


def write_table(rows: list[dict], out: Path) -> None:
    lines = [
        "| task | demos | steps | train (s) | success per seed | mean ± std |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        per_seed = ", ".join(f"{s['success_rate']:.0%}" for s in r["per_seed"])
        lines.append(f"| {r['task']} | {r['demos']} | {r['steps']} | {r['train_s']:.0f} | {per_seed} | "
                     f"{r['success_rate']:.1%} ± {r['std']:.1%} |")  # fmt: skip
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {out}")
