"""``reel record``: demonstrations from a device (or the scripted expert) into episodes."""

from __future__ import annotations

import argparse
import threading
import time
from contextlib import ExitStack
from pathlib import Path

import rerun as rr
import zenoh
from rich.live import Live

from roboreel.control.experts.operator import ExpertOperator
from roboreel.control.robot_node import REJECTIONS, RobotNode
from roboreel.recorder.devices import DEVICES, DeviceError, ReplayDevice
from roboreel.recorder.operators import DeviceOperator
from roboreel.recorder.perturbation import Perturbation
from roboreel.recorder.recorder_node import RecorderNode
from roboreel.recorder.session import EpisodeResult, RecordingSession, SessionConfig
from roboreel.replay.actions import command_counts, late_actions, missed_steps, recorded_actions
from roboreel.replay.view.live import LiveView
from roboreel.schemas.operator import Operator
from roboreel.schemas.transport import node_session, open_session

from .node_cmd import add_robot_arguments, add_zenoh_arguments, robot_config
from .render import console, table
from .view_cmd import show


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    record = subparsers.add_parser(
        "record",
        help="record demonstrations into episodes",
        description="Record EPISODES demonstrations of TASK into DIR, one MCAP episode each. The robot, the "
        "device and the recorder run in this process (no router needed), or, with --robot-remote, the robot "
        "is a `reel robot` node reached through the router. The operator marks each episode success, failure "
        "or discard (deleted); the scripted expert marks its own.",
    )
    add_robot_arguments(record, speed=0.0)
    record.add_argument(
        "--device",
        required=True,
        help=f"who operates: {', '.join(DEVICE_FORMS)} (replay:EPISODE.mcap replays an earlier episode's actions)",
    )
    record.add_argument("--episodes", type=int, default=1)
    record.add_argument("--out", required=True, type=Path, help="dataset directory")
    record.add_argument("--seed", type=int, default=0, help="seed of the first episode (then seed + 1, ...)")
    record.add_argument("--max-steps", type=int, default=3000, help="control steps per episode before it fails")
    record.add_argument("--operator", default="", help="operator name written into the episodes")
    record.add_argument(
        "--ring",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="keep the last SECONDS in memory; the device's save button writes them into an episode of their own",
    )
    record.add_argument(
        "--robot-remote", action="store_true", help="record a robot node started elsewhere (`reel robot`)"
    )
    record.add_argument(
        "--robot-timeout",
        type=float,
        default=5.0,
        metavar="SECONDS",
        help="how long a silent robot is waited for (a node restarting) before the recording stops (default 5)",
    )
    perturb = record.add_argument_group(
        "perturbation (DART)",
        "Noise on the commands the robot executes while the operator corrects it; each episode keeps the "
        "operator's own commands on teleop/action, which training takes as labels. A scripted expert never errs, "
        "so without it a policy never sees a recovery. Off by default; see recorder/perturbation.py.",
    )
    perturb.add_argument("--perturb-position", type=float, default=0.0, metavar="M",
                         help="standard deviation of the noise on an ee_delta's translation, metres")  # fmt: skip
    perturb.add_argument("--perturb-rotation", type=float, default=0.0, metavar="RAD",
                         help="standard deviation of the noise on an ee_delta's rotation, radians")  # fmt: skip
    perturb.add_argument("--perturb-correlation", type=float, default=0.0, metavar="R",
                         help="share of each step's noise kept the next step, in [0, 1) (0: white noise)")  # fmt: skip
    record.add_argument(
        "--view",
        nargs="?",
        const="spawn",
        metavar="WHERE",
        help="show the robot's topics live in rerun while recording: in a viewer here (spawn, the default), served "
        "on loopback (serve, ports 9876 and 9090) or into an .rrd file",
    )
    add_zenoh_arguments(record)
    record.set_defaults(run=run_record, graceful=True)


#: Fraction of late actions (see ``late_actions``) above which the summary warns.
LATE_WARNING = 0.02
#: ``--device`` values: the task's scripted expert, then the teleop devices of ``recorder.devices.DEVICES``.
DEVICE_FORMS = ("scripted", *(f"{n}:{d.argument}" if d.argument else n for n, d in DEVICES.items()))


def _operator(args: argparse.Namespace) -> Operator:
    name, _, argument = args.device.partition(":")
    if name == "scripted":
        return ExpertOperator(args.task)
    device = DEVICES.get(name)
    if device is None or bool(argument) != bool(device.argument):
        raise DeviceError(f"unknown device {args.device!r}; use one of {', '.join(DEVICE_FORMS)}")
    if device is ReplayDevice:  # the recorder may not read episodes (ARCHITECTURE.md section 1): read them here
        return DeviceOperator(ReplayDevice(*recorded_actions(argument, f"{args.robot}/action")))
    return DeviceOperator(device())


def _status(result: EpisodeResult, recorder: RecorderNode, started: float, total: int, index: int) -> str:
    counts = recorder.topic_counts()
    dropped = sum(c.dropped for c in counts.values())
    gaps = sum(c.gaps for c in counts.values())
    elapsed = time.monotonic() - started
    rates = {t.split("/", 1)[-1]: c.received for t, c in counts.items() if t.endswith(("joint_states", "sim_state"))}
    rate_text = "  ".join(f"{name} {n / max(elapsed, 1e-9):.0f}/s" for name, n in rates.items())
    return (
        f"episode {index + 1}/{total}  {elapsed:5.1f} s  step {result.steps}  {rate_text}  "
        f"dropped {dropped}  gaps {gaps}"
    )


def _view_beside(args: argparse.Namespace, session: zenoh.Session, stack: ExitStack) -> None:
    """The live view (``reel view --live``) on the recording's session, on a thread of its own until the end."""
    rec = rr.RecordingStream("roboreel", recording_id=f"live-{args.robot}")
    output = show(rec, args.view, stack)
    view = LiveView(session, rec, args.robot)
    stop = threading.Event()
    thread = threading.Thread(target=view.run, args=(stop,), name="live view", daemon=True)
    thread.start()

    def close() -> None:
        stop.set()
        thread.join(10)
        rec.flush()
        rec.disconnect()  # an .rrd file is closed (its footer written)
        console.print(view.summary.describe() + (f"; wrote {output}" if output else ""))

    stack.callback(close)


def run_record(args: argparse.Namespace) -> int:
    perturbation = Perturbation(args.perturb_position, args.perturb_rotation, args.perturb_correlation)
    with ExitStack() as stack:
        if args.robot_remote:
            session = node_session(args.zenoh_config, args.router)
        else:
            session = open_session(config_file=args.zenoh_config)
        stack.callback(session.close)
        if args.view:
            _view_beside(args, session, stack)
        if not args.robot_remote:
            robot = RobotNode(session, robot_config(args, args.seed))
            stop = threading.Event()
            thread = threading.Thread(target=robot.run, args=(stop,), name="robot", daemon=True)
            thread.start()
            stack.callback(robot.close)
            stack.callback(thread.join, 10)
            stack.callback(stop.set)
        recorder = RecorderNode(session, args.out, (f"{args.robot}/**", "teleop/**"), ring_seconds=args.ring)
        stack.callback(recorder.close)
        operator = _operator(args)
        config = SessionConfig(
            args.task, args.episodes, args.seed, args.robot, args.max_steps, args.operator, args.robot_timeout,
            perturbation,
        )  # fmt: skip
        results: list[EpisodeResult] = []
        with Live(console=console, transient=True, refresh_per_second=4) as live:
            started = [time.monotonic()]

            def on_step(result: EpisodeResult, rec: RecorderNode) -> None:
                if result.steps == 1:
                    started[0] = time.monotonic()
                if result.steps % 5 == 0:
                    live.update(_status(result, rec, started[0], args.episodes, len(results)))

            recording = RecordingSession(session, recorder, operator, config, on_step=on_step, stop=args.stop)
            stack.callback(recording.close)
            for i in range(args.episodes):
                if recording.stopped:  # SIGTERM and the like: the episode under way was closed, no other begins
                    break
                result = recording.record_episode(args.seed + i)
                results.append(result)
                console.print(
                    f"{result.episode_id}: {result.outcome} after {result.steps} steps ({result.seconds:.1f} s)"
                    + (f" - {result.reason}" if result.reason else "")
                )
        _summary(results, recording.saved, args.robot)
    return 0


def _summary(results: list[EpisodeResult], saved: list[Path], robot: str) -> None:
    kept = [r for r in results if r.outcome != "discarded"]
    successes = sum(r.outcome == "success" for r in results)
    dropped = sum(sum(r.counts.dropped.values()) for r in results)
    gaps = sum(sum(r.counts.gaps.values()) for r in results)
    mean_steps = sum(r.steps for r in results) / max(1, len(results))
    lateness = [late_actions(r.path, f"{robot}/action") for r in kept if r.path]
    late, actions = sum(n for n, _ in lateness), sum(total for _, total in lateness)
    missed = sum(missed_steps(r.path, robot) for r in kept if r.path)
    commands = [command_counts(r.path, robot) for r in kept if r.path]
    rejected = sum(n for counts in commands for outcome, n in counts.items() if outcome in REJECTIONS)
    columns = ["episodes", "kept", "success rate", "mean steps", "messages", "dropped", "gaps", "late actions",
               "missed steps", "rejected commands"]  # fmt: skip
    row = (len(results), len(kept), f"{successes / max(1, len(results)):.0%}", f"{mean_steps:.0f}",
           sum(r.counts.total for r in results), dropped, gaps, f"{late} of {actions}", missed, rejected)  # fmt: skip
    console.print(table("recording", columns, [row], right=columns))
    if late > LATE_WARNING * max(1, actions):
        console.print(
            f"[yellow]{late} of {actions} actions reached the robot after it had stepped on with the previous one: "
            "the operator acted on states a step old, and a policy trained on these episodes will not see that lag "
            "when it runs. The robot stepped without waiting for its operator: record through `reel record` (whose "
            "session the robot waits for) or with a robot node of this version, in lock-step.[/yellow]"
        )
    if missed:
        console.print(
            f"[yellow]{missed} control steps went by without an answer from the operator within the robot's "
            "--command-timeout: the robot held its targets there (see <robot>/log in the episodes).[/yellow]"
        )
    if rejected:
        console.print(
            f"[yellow]{rejected} commands sent to the robot were rejected and never applied (see the "
            "command/counts lines on <robot>/log in the episodes).[/yellow]"
        )
    for path in saved:
        console.print(f"ring buffer saved to {path}")
