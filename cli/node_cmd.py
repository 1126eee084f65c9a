"""``reel router``, ``reel robot`` and ``reel policy``: the nodes a lab starts as their own processes."""

from __future__ import annotations

import argparse
import contextlib
import threading
import time

from rich.live import Live

from roboreel.control.robot_node import COMMAND_OUTCOMES, REJECTIONS, RobotNode, RobotNodeConfig, RobotNodeStats
from roboreel.schemas.transport import DEFAULT_ROUTER, node_session, open_router

from .render import console, errors, table
from .task_cmd import add_libero_option
from .zenoh_options import add_zenoh_arguments


def add_robot_arguments(parser: argparse.ArgumentParser, *, speed: float) -> None:
    """The options of the simulated robot, shared by `reel robot` and `reel record` (``speed``: the default)."""
    parser.add_argument(
        "--task",
        required=True,
        help="built-in or LIBERO task name (libero_goal/...) or task file (.bddl, .yaml, .toml)",
    )
    add_libero_option(parser)
    parser.add_argument("--robot", default="panda", help="topic prefix of the robot (default panda)")
    parser.add_argument(
        "--cameras", default="", help="comma-separated cameras to publish: agentview, eye_in_hand, side (default none)"
    )
    parser.add_argument("--image-size", type=int, default=128, help="camera width and height in pixels")
    parser.add_argument("--raw-images", action="store_true", help="publish raw rgb8 frames instead of JPEG")
    parser.add_argument("--segmentation", action="store_true",
                        help="publish each camera's per-pixel part ids beside its images (cameras/<camera>/"
                        "segmentation, 32SC1; the robot's info service names the ids)")  # fmt: skip
    parser.add_argument("--state-hz", type=float, default=100.0, help="joint state rate (default 100)")
    parser.add_argument(
        "--speed",
        type=float,
        default=speed,
        help=f"simulated seconds per wall second (default {speed:g}; 1: real time; 0: as fast as the slowest "
        "participant: while a commander (operator, policy, evaluation) is attached the robot steps in lock-step, "
        "once the answer to its latest observation has arrived; a person's device answers in real time)",
    )
    parser.add_argument(
        "--command-timeout",
        type=float,
        default=1.0,
        metavar="SECONDS",
        help="lock-step: how long the robot waits for the answer to an observation before it steps holding its "
        "targets and counts a missed step (default 1)",
    )


def robot_config(args: argparse.Namespace, seed: int = 0) -> RobotNodeConfig:
    cameras = tuple(c for c in args.cameras.split(",") if c)
    return RobotNodeConfig(
        task=args.task,
        robot=args.robot,
        cameras=cameras,
        image_size=args.image_size,
        jpeg=not args.raw_images,
        state_hz=args.state_hz,
        speed=args.speed,
        seed=seed,
        command_timeout=args.command_timeout,
        segmentation=args.segmentation,
    )


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    router = subparsers.add_parser(
        "router",
        help="run the Zenoh router that separately started nodes connect to",
        description="Run a Zenoh router (loopback only unless --zenoh-config says otherwise) until Ctrl-C.",
    )
    router.add_argument("--listen", default=DEFAULT_ROUTER, help=f"endpoint to listen on (default {DEFAULT_ROUTER})")
    router.add_argument("--zenoh-config", metavar="FILE", help="a Zenoh JSON5 config used as is")
    router.add_argument("--duration", type=float, help="stop after this many seconds (default: run until Ctrl-C)")
    router.set_defaults(run=run_router, graceful=True)

    robot = subparsers.add_parser(
        "robot",
        help="run the simulated Panda as a node: state and cameras out, commands in",
        description="Run the simulated robot in real time behind Zenoh topics (<robot>/joint_states, ee_pose, "
        "gripper, cameras/*, object_states, task_status, sim_state, action) until Ctrl-C. It holds its pose "
        "until commands arrive on <robot>/command; services <robot>/service/reset|state|info.",
    )
    add_robot_arguments(robot, speed=1.0)
    robot.add_argument("--seed", type=int, default=0, help="seed of the first reset")
    robot.add_argument("--duration", type=float, help="stop after this many seconds (default: run until Ctrl-C)")
    add_zenoh_arguments(robot)
    robot.set_defaults(run=run_robot, graceful=True)

    policy = subparsers.add_parser(
        "policy",
        help="run a trained policy as a node: the robot's topics in, commands out",
        description="Run a policy as a Zenoh node until Ctrl-C: it reads the robot's topics, answers every "
        "observation with a command on <robot>/command (and what the policy produced on <robot>/policy_output), "
        "and declares itself the robot's commander, so a `reel robot` steps in lock-step with it. An observation "
        "with sim_state.step 0 begins an episode (the policy is reset with the task's instruction).",
    )
    policy.add_argument(
        "policy", metavar="RUN", help="a training run or checkpoint directory, zero, or constant:dx,...,gripper"
    )
    policy.add_argument("--robot", default="panda", help="topic prefix of the robot (default panda)")
    policy.add_argument("--duration", type=float, help="stop after this many seconds (default: run until Ctrl-C)")
    add_zenoh_arguments(policy)
    policy.set_defaults(run=run_policy, graceful=True)


def run_router(args: argparse.Namespace) -> int:
    session = open_router(args.listen, args.zenoh_config)
    console.print(f"router listening on {args.listen}" if not args.zenoh_config else f"router up ({args.zenoh_config})")
    try:
        args.stop.wait(args.duration)  # --duration, or until SIGTERM / SIGINT / SIGHUP
    finally:
        session.close()
    console.print(f"router {args.listen} stopped" + (f" ({args.stop.reason})" if args.stop.is_set() else ""))
    return 0


def run_robot(args: argparse.Namespace) -> int:
    session = node_session(args.zenoh_config, args.router)
    node = RobotNode(session, robot_config(args, args.seed))
    stop = threading.Event()

    def serve() -> None:
        with contextlib.suppress(Exception):  # kept in node.failure and reported below in one line, no traceback
            node.run(stop)

    thread = threading.Thread(target=serve, name="robot", daemon=True)
    thread.start()
    console.print(f"robot {args.robot} running {node.env.task.name} (connected to {args.router}); Ctrl-C stops it")
    try:
        end = None if args.duration is None else time.monotonic() + args.duration
        with Live(console=console, transient=True, refresh_per_second=4) as live:
            # --duration, until SIGTERM / SIGINT / SIGHUP, or until the control loop dies
            while thread.is_alive() and (end is None or time.monotonic() < end) and not args.stop.wait(0.2):
                live.update(_robot_status(node.stats))
    finally:
        stop.set()
        thread.join(timeout=10)
        node.close()
        session.close()
        _robot_summary(args.robot, node.stats)
    if node.failure is not None:
        errors.print(f"reel: error: {node.stopped}", soft_wrap=True, markup=False)
        return 1
    return 0


def _robot_status(s: RobotNodeStats) -> str:
    """The live line of `reel robot`: every command counted, rejections by cause."""
    rejected = "  ".join(f"{cause} {s.commands[cause]}" for cause in REJECTIONS if s.commands[cause])
    return (
        f"step {s.control_steps}  applied {s.commands['applied']}  clamped {s.commands['clamped']}  "
        f"unstamped {s.commands['unstamped']}  holds {s.commands['hold']}  superseded {s.commands['superseded']}  "
        f"rejected {s.rejected}{f' ({rejected})' if rejected else ''}  missed {s.missed_steps}  late {s.late_steps}"
    )


def _robot_summary(robot: str, s: RobotNodeStats) -> None:
    columns = ["control steps", "commands", "missed steps", "late steps", "resets"]
    console.print(table(f"robot {robot}", columns, [(s.control_steps, s.counted, s.missed_steps, s.late_steps,
                                                     s.resets)]))  # fmt: skip
    outcomes = [(outcome, s.commands[outcome]) for outcome in COMMAND_OUTCOMES if s.commands[outcome]]
    if outcomes:
        console.print(table("what became of the commands", ["outcome", "commands"], outcomes, right=["commands"]))
    if s.rejected:
        console.print(f"[yellow]{s.rejected} commands rejected; the last: {s.last_rejection}[/yellow]")


def run_policy(args: argparse.Namespace) -> int:
    from roboreel.control.policy_node import PolicyNode
    from roboreel.learn.robot_policy import policy_from  # torch: only for this command

    policy = policy_from(args.policy)
    session = node_session(args.zenoh_config, args.router)
    node = PolicyNode(session, policy, robot=args.robot)
    console.print(f"policy {args.policy} commanding {args.robot} (connected to {args.router}); Ctrl-C stops it")
    try:
        args.stop.wait(args.duration)  # --duration, or until SIGTERM / SIGINT / SIGHUP
    finally:
        node.close()
        session.close()
        s = node.stats
        act_ms = s.act_ns / max(1, s.answered) / 1e6
        row = (s.answered, s.episodes, s.failures, f"{act_ms:.2f}", s.last_error or "-")
        console.print(table(f"policy {args.policy}", ["answered", "episodes", "failures", "ms per act", "last error"],
                            [row]))  # fmt: skip
    return 0
