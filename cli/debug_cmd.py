"""``reel debug``: re-simulate an episode exactly, compare a policy with it, branch from it, or step through it."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from rich.progress import Progress

from roboreel.control.debugger.against_policy import compare_policy
from roboreel.control.debugger.branch import branch
from roboreel.control.debugger.recorded import NotResimulable, load_run
from roboreel.control.debugger.resim import resimulate
from roboreel.replay.debugger.stepper import Stepper
from roboreel.replay.episode_reader import EpisodeReader

from .render import console, table

#: Rows of a per-step table printed in full; longer runs show the first and last ones and the worst.
TABLE_ROWS = 20


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    debug = subparsers.add_parser(
        "debug",
        help="re-simulate an episode, compare a policy with it, branch from it, or step through it",
        description="Debug a recorded episode. --resim restores the recorded initial simulator state, re-applies "
        "the recorded actions through the same controller and reports the per-step divergence of the TCP, joints "
        "and objects, ending with `max_divergence <metres>` (exit 1 above --tolerance). --policy runs a policy on "
        "the recorded states and shows its action beside the recorded one; with --branch STEP it runs the policy "
        "closed-loop from the exact state at STEP and records the branch as a new episode linked to its parent. "
        "--step is an interactive stepper (n/p/j/s/t/l/q).",
    )
    debug.add_argument("episode", type=Path, metavar="EPISODE", help="episode file (.mcap)")
    mode = debug.add_mutually_exclusive_group(required=True)
    mode.add_argument("--resim", action="store_true", help="re-simulate the recorded actions exactly")
    mode.add_argument(
        "--policy",
        metavar="CKPT",
        help="a policy: a training run or checkpoint directory, zero, or constant:dx,dy,dz,droll,dpitch,dyaw,g",
    )
    mode.add_argument("--step", action="store_true", help="step through the messages interactively")
    debug.add_argument("--tolerance", type=float, default=1e-9, help="--resim: largest allowed divergence in metres")
    debug.add_argument(
        "--branch", type=int, metavar="STEP", help="--policy: run it closed-loop from recorded step STEP"
    )
    debug.add_argument("--out", type=Path, help="--branch: directory of the branch episode (default: the parent's)")
    debug.add_argument("--max-steps", type=int, default=200, help="--branch: control steps before it fails")
    debug.add_argument("--rrd", type=Path, help="also write the divergence or the action comparison as rerun plots")
    debug.set_defaults(run=run_debug)


def run_debug(args: argparse.Namespace) -> int:
    if args.step:
        with EpisodeReader(args.episode) as reader:
            Stepper(reader).run(sys.stdin, sys.stdout)
        return 0
    run = load_run(args.episode)
    if args.resim:
        return _resim(run, args)
    from roboreel.learn.robot_policy import policy_from  # torch: only when a policy is asked for

    policy = policy_from(args.policy)
    if args.branch is not None:
        return _branch(run, policy, args)
    return _compare(run, policy, args)


def _rows(items: list, worst) -> list:
    """All rows of a short run; else the first and last few and the worst, in order."""
    if len(items) <= TABLE_ROWS:
        return items
    keep = set(range(5)) | set(range(len(items) - 5, len(items))) | {items.index(worst)}
    return [items[i] for i in sorted(keep)]


def _resim(run, args) -> int:
    with Progress(console=console, transient=True) as progress:
        bar = progress.add_task("re-simulating", total=len(run.steps) - 1)
        result = resimulate(run, lambda n: progress.advance(bar, n))
    t0 = run.steps[0].stamp
    rows = [(s.step, f"{(s.stamp - t0) / 1e9:.2f}", f"{s.ee_m:.3g}", f"{s.joints_rad:.3g}", f"{s.objects_m:.3g}")
            for s in _rows(result.steps, result.worst)]  # fmt: skip
    columns = ["step", "t (s)", "TCP (m)", "joints (rad)", "objects (m)"]
    console.print(table(f"{run.path.name}: re-simulated {len(result.steps)} steps", columns, rows, right=columns))
    if args.rrd:
        steps = result.steps
        series = {"tcp_m": [s.ee_m for s in steps], "joints_rad": [s.joints_rad for s in steps]}
        series["objects_m"] = [s.objects_m for s in steps]
        _plot(args.rrd, run, series, [s.stamp for s in steps], "resim")
    console.print(f"max_divergence {result.max_divergence:.6g}")
    return 0 if result.max_divergence <= args.tolerance else 1


def _compare(run, policy, args) -> int:
    with Progress(console=console, transient=True) as progress:
        bar = progress.add_task("asking the policy", total=sum(1 for s in run.steps if s.actions))
        rows = compare_policy(run, policy, lambda n: progress.advance(bar, n))
    if not rows:
        raise NotResimulable(f"{run.path} has no recorded actions to compare with")
    worst = max(rows, key=lambda r: r.error)
    fmt = lambda v: " ".join(f"{x:+.3f}" for x in v)  # noqa: E731
    skills = any(r.skill_index >= 0 for r in rows)  # a hierarchical policy: which skill answered, too
    shown = [(r.step, fmt(r.recorded), fmt(r.predicted), f"{r.error:.4f}", *([str(r.skill_index)] * skills))
             for r in _rows(rows, worst)]  # fmt: skip
    title = f"{run.path.name}: {args.policy} against {len(rows)} recorded actions ({rows[0].space} + gripper)"
    columns = ["step", "recorded", "policy", "error", *(["skill"] * skills)]
    console.print(table(title, columns, shown, right=["step", "error", "skill"]))
    if args.rrd:
        series = {"error": [r.error for r in rows]}
        if skills:
            series["skill"] = [float(r.skill_index) for r in rows]
        for k in range(len(rows[0].recorded)):
            series[f"recorded/{k}"] = [r.recorded[k] for r in rows]
            series[f"policy/{k}"] = [r.predicted[k] for r in rows]
        _plot(args.rrd, run, series, [r.stamp for r in rows], "policy")
    errors = np.array([r.error for r in rows])
    console.print(f"mean_error {errors.mean():.6g}  max_error {errors.max():.6g} (step {worst.step})")
    return 0


def _branch(run, policy, args) -> int:
    out = args.out or run.path.parent
    with console.status(f"branching from step {args.branch} (at most {args.max_steps} steps)"):
        result = branch(run, args.branch, policy, out, policy_name=args.policy, max_steps=args.max_steps)
    outcome = "success" if result.success else "failure"
    console.print(
        f"branch {result.path} ({outcome} after {result.steps} steps), parent {run.path.name} step {args.branch}"
    )
    return 0


def _plot(path: Path, run, series: dict[str, list[float]], stamps: list[int], name: str) -> None:
    import rerun as rr  # only when asked: rerun is a heavy import

    from roboreel.replay.view.streams import at

    rec = rr.RecordingStream("roboreel", recording_id=f"{run.path.name}-{name}")
    rec.save(path)
    for key, values in series.items():
        rec.send_columns(f"/debug/{name}/{key}", indexes=at(np.array(stamps)),
                         columns=rr.Scalars.columns(scalars=np.asarray(values, float)))  # fmt: skip
    rec.flush()
    console.print(f"wrote {path}")
