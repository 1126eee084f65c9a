"""``reel imitate``: imitate one RGB-D video (ORION): its plan executed by the robot in layouts it never showed."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from .render import console, print_json, table


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    cmd = subparsers.add_parser(
        "imitate",
        help="imitate one RGB-D video: its object-centric plan executed by the robot in new layouts (ORION)",
        description="Build the plan of VIDEO.mcap (a `reel record-video` episode), or read it back from its sidecar "
        "VIDEO.plan.mcap: an Open-world Object Graph at each keyframe where the objects' motion changes (object "
        "clouds, keypoint tracks, contacts, the hand). Then execute it on TASK in LAYOUTS new layouts (reset seeds "
        "from --seed on, the video's own left out): the robot's camera localizes the plan's objects, registers "
        "their clouds (FPFH, RANSAC, ICP), and carries each step's target along the video's keypoint path, warped "
        "from where it is to where its reference says it ends, through the robot loop. Every execution is recorded "
        "as an episode under --out; a failure says why (no keyframe matched, the registration's fitness, the goal's "
        "predicates left unmet).",
    )
    cmd.add_argument("video", type=Path, metavar="VIDEO.mcap", help="a video episode (reel record-video)")
    cmd.add_argument("--task", required=True, help="the task to execute it on (a built-in or LIBERO task)")
    cmd.add_argument("--layouts", type=int, default=20, help="new layouts to execute it in (default 20)")
    cmd.add_argument("--seed", type=int, default=100, help="reset seed of the first layout (default 100)")
    cmd.add_argument("--method", choices=("orion", "hand", "flow"), default="orion",
                     help="orion: the objects' motion (default); hand: the baseline imitating the hand's motion "
                     "(each step the video's motion from where its target is, wherever the reference is now); flow: "
                     "ORION with dense optical flow (Farnebäck) carrying the keypoints instead of tracking them "
                     "(its plan in VIDEO.plan-flow.mcap)")  # fmt: skip
    cmd.add_argument("--localize", choices=("segmentation", "colour"), default="segmentation",
                     help="how the video's objects are found: segmentation (the video's own masks, a sim: video's "
                     "default) or colour (the OpenCV backend: each object by its colour, --colour or, for a sim: "
                     "video, its scene's; its plan in VIDEO.plan-colour.mcap)")  # fmt: skip
    cmd.add_argument("--colour", action="append", default=[], metavar="NAME=#RRGGBB",
                     help="an object's colour for --localize colour (repeat for each object)")  # fmt: skip
    cmd.add_argument("--camera", action="append", dest="cameras", metavar="NAME",
                     help="a robot camera whose clouds the objects are seen in (repeat for several, fused; default "
                     "agentview, side and eye_in_hand: one alone misses an object behind another)")  # fmt: skip
    cmd.add_argument("--max-steps", type=int, help="control steps before an execution fails (default 600 for "
                     "each step of the plan: a pick and place is one)")  # fmt: skip
    cmd.add_argument("--out", type=Path, help="where the executions are recorded (default: beside the video, "
                     "VIDEO-imitate/, VIDEO-imitate-METHOD/ for a baseline)")  # fmt: skip
    cmd.add_argument("--json", action="store_true", help='print {"success_rate": ..., "layouts": [...]}')
    cmd.set_defaults(run=run_imitate)


def run_imitate(args: argparse.Namespace) -> int:
    from roboreel.learn.orion.colour_masks import parse_colours
    from roboreel.learn.orion.imitate import CAMERAS, imitate  # the simulator, PLACO and open3d: only when it runs

    colours = parse_colours(args.colour) if args.localize == "colour" else None
    cameras = tuple(args.cameras or CAMERAS)

    variant = [v for v in (args.method if args.method != "orion" else "", "colour" if colours is not None else "") if v]
    suffix = "-imitate" + "".join(f"-{v}" for v in variant)
    out = args.out or args.video.with_name(args.video.name.removesuffix(".mcap") + suffix)
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=True, disable=args.json) as progress:
        bar = progress.add_task(f"executing in {args.layouts} layouts", total=args.layouts)
        result = imitate(args.video, args.task, args.layouts, args.seed, out, args.max_steps,
                         lambda layout: progress.advance(bar), args.method, colours, cameras)  # fmt: skip
    if args.json:
        print_json(result.to_dict())
        return 0
    rows = [(la.seed, "success" if la.success else "failure", la.steps, la.reason or "-") for la in result.layouts]
    console.print(table(f"{args.task} from {args.video.name} ({args.method}): plan {result.plan.name}",
                        ["layout seed", "outcome", "steps", "why it failed"], rows))  # fmt: skip
    failed = len(result.layouts) - sum(la.success for la in result.layouts)
    console.print(f"success rate {result.success_rate:.0%} ({len(result.layouts) - failed} of {len(result.layouts)} "
                  f"layouts); episodes in {out}")  # fmt: skip
    return 0
