"""ORION in simulation: one video of each task, its plan executed by the Panda in 20 layouts the video never showed.

For each task: ``reel record-video --source sim:TASK`` films the floating hand doing it (seed 0,
the 'demo' camera, none of the robot's), then ``reel imitate VIDEO --task TASK --layouts N --seed
100 --method M --json`` builds the plan and executes it, for ORION and its two baselines (the
hand's motion, dense optical flow) on the same layouts; the table says each success rate and why
the failures failed. With ``--views``, one task is filmed again from other camera poses against
other backgrounds (``--camera-eye``, ``--background``) and ORION executes each video's plan: how
much the video's look moves the result. Videos and executions are kept under
``experiments/work/orion`` and reused, so a stopped run resumes; the notes under "## Reading" are kept.

    python experiments/orion.py --layouts 20 --views suite_goal/put_cube_in_basket
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from pathlib import Path

from common import ROOT, kept_notes, reel

from roboreel.replay.index import episodes_in, scan

NOTES = "## Reading"
#: Two multi-step rearrangements of LIBERO-10: two mugs onto two plates, two boxes into a basket.
MUGS = (
    "libero_10/LIVING_ROOM_SCENE5_put_the_white_mug_on_the_left_plate_and_put_the_yellow_and_white_mug_on_the_"
    "right_plate"
)
BOXES = "libero_10/LIVING_ROOM_SCENE2_put_both_the_cream_cheese_box_and_the_butter_in_the_basket"
TASKS = ["pick_place_cube", "suite_goal/put_cube_in_basket", "suite_goal/put_mug_on_plate", MUGS, BOXES]
#: Frames of a video that shows two moves: the demonstration is spread over the frames, and two moves in 60
#: frames follow so fast that the keyframes of the second fall together with the first's.
FRAMES = {MUGS: 120, BOXES: 120}
METHODS = ["orion", "hand", "flow"]
#: The robustness check's videos: (camera eye, background); the table's centre is looked at from each.
VIEWS = [((0.55, -0.35, 1.5), "plain"), ((0.2, 0.65, 1.45), "wood"), ((-0.04, -0.7, 1.5), "checker")]
TARGET = (-0.04, 0.0, 0.8)
DEFAULT_EYE = (0.55, -0.35, 1.5)  # the demo camera's (control/video_demo.py)


def video_of(folder: Path, task: str, frames: int, eye: tuple | None = None, background: str = "plain") -> Path:
    """The video in ``folder`` (recorded when there is none)."""
    if not (folder.is_dir() and episodes_in(folder)):
        view = [f"--camera-eye={','.join(map(str, eye))}", "--background", background] if eye else []  # "=": -0.04,...
        reel("record-video", "--source", f"sim:{task}", "--out", str(folder), "--frames", str(frames), *view)
    return episodes_in(folder)[0]


def imitated(video: Path, task: str, folder: Path, layouts: int, method: str, measure: bool = True) -> dict | None:
    """``reel imitate``'s answer for ``layouts`` layouts: saved, or the first of a longer run's, or measured (None
    when it is not there and ``measure`` is off)."""
    longer = sorted(folder.glob(f"imitate-{method}-*.json"), key=lambda p: int(p.stem.rsplit("-", 1)[1]))
    longer = [p for p in longer if int(p.stem.rsplit("-", 1)[1]) >= layouts]
    if longer:
        answer = json.loads(longer[0].read_text())
        kept = answer["layouts"][:layouts]
        return answer | {"layouts": kept, "success_rate": sum(la["success"] for la in kept) / len(kept)}
    saved = folder / f"imitate-{method}-{layouts}.json"
    if not saved.exists() and not measure:
        return None
    if not saved.exists():
        answer = reel("imitate", str(video), "--task", task, "--layouts", str(layouts), "--seed", "100", "--method",
                      method, "--out", str(folder / f"executions-{method}"), "--json", capture=True)  # fmt: skip
        saved.write_text(answer)
    return json.loads(saved.read_text())


def so_far(executions: Path, task: str) -> str:
    """What a stopped run's executions of ``task`` under ``executions`` say: successes of the layouts finished."""
    folder = executions / task.replace("/", "__")
    outcomes = scan(folder, use_cache=False)["outcome"].to_list() if folder.is_dir() and episodes_in(folder) else []
    done = [o for o in outcomes if o in ("success", "failure")]
    return f"not measured yet ({done.count('success')}/{len(done)} so far)" if done else "not measured yet"


def _cell(result: dict | str) -> str:
    if isinstance(result, str):
        return result
    successes = sum(la["success"] for la in result["layouts"])
    return f"**{result['success_rate']:.0%}** ({successes}/{len(result['layouts'])})"


def _why(result: dict | str) -> str:
    if isinstance(result, str):
        return "-"
    why = Counter(la["reason"] for la in result["layouts"] if not la["success"])
    return "; ".join(f"{n}: {reason}" for reason, n in why.most_common()) or "-"


def _angle(a: tuple, b: tuple) -> float:
    """Degrees between two cameras' lines of sight to the table's centre."""
    u, v = ([p - t for p, t in zip(e, TARGET, strict=True)] for e in (a, b))
    cos = sum(x * y for x, y in zip(u, v, strict=True)) / math.dist(a, TARGET) / math.dist(b, TARGET)
    return math.degrees(math.acos(max(-1.0, min(1.0, cos))))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--tasks", nargs="+", default=TASKS)
    parser.add_argument("--methods", nargs="+", default=METHODS, choices=METHODS)
    parser.add_argument("--layouts", type=int, default=20)
    parser.add_argument("--baseline-layouts", type=int, default=20,
                        help="layouts the baselines run in: the first of ORION's")  # fmt: skip
    parser.add_argument("--frames", type=int, default=60, help="frames of each video (10 a second)")
    parser.add_argument("--views", metavar="TASK", help="film TASK from three camera poses and backgrounds too")
    parser.add_argument(
        "--measure-only",
        action="store_true",
        help="write the table from what is measured; start nothing (a stopped run: its layouts so far)",
    )
    parser.add_argument("--work", type=Path, default=ROOT / "experiments" / "work" / "orion")
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "orion.md")
    args = parser.parse_args(argv)
    rows = []
    for task in args.tasks:
        folder = args.work / task.replace("/", "__")
        video = video_of(folder / "video", task, FRAMES.get(task, args.frames))
        results = {m: imitated(video, task, folder, args.layouts if m == "orion" else args.baseline_layouts, m,
                               not args.measure_only) or so_far(folder / f"executions-{m}", task)
                   for m in args.methods}  # fmt: skip
        rows.append(f"| `{task}` | {' | '.join(_cell(results[m]) for m in args.methods)} | "
                    f"{_why(results[args.methods[0]])} |")  # fmt: skip
    views = []
    if args.views:
        folder = args.work / "views" / args.views.replace("/", "__")
        for i, (eye, background) in enumerate(VIEWS):
            # the default camera against the plain background films the task's own video again: that one is used
            same = eye == DEFAULT_EYE and background == "plain" and args.views in args.tasks
            where = args.work / args.views.replace("/", "__") if same else folder / f"video-{i}"
            video = video_of(where / "video", args.views, args.frames, eye, background)
            result = imitated(video, args.views, where, args.layouts, "orion", not args.measure_only) or so_far(
                where / "executions-orion", args.views
            )
            apart = ", ".join(f"{_angle(eye, other):.0f}°" for other, _ in VIEWS if other != eye)
            views.append(f"| {','.join(map(str, eye))} | {background} | {apart} | {_cell(result)} | {_why(result)} |")
    command = f"python experiments/orion.py --tasks {' '.join(args.tasks)} --layouts {args.layouts}"
    command += f" --baseline-layouts {args.baseline_layouts}" if args.baseline_layouts != args.layouts else ""
    fewer = args.baseline_layouts != args.layouts
    heads = [f"{m} (first {args.baseline_layouts})" if m != "orion" and fewer else m for m in args.methods]
    lines = [
        "# ORION in simulation: one video a task, executed in new layouts",
        "",
        f"`{command}{f' --views {args.views}' if args.views else ''}`: for each task one {args.frames}-frame "
        "128 x 128 video of the floating hand (120 frames for the two-move tasks; `reel record-video --source "
        "sim:TASK`, seed 0, the 'demo' camera: front right of the table, 0.7 m above it), then `reel imitate "
        "--method M` in the same layouts (reset seeds from 100 on, the video's left out; 600 control steps for each "
        "step of the plan): the plan's objects localized by the segmentation of the robot's three cameras "
        "(agentview, side, eye in hand) fused, registered, and carried along the video's warped keypoint paths "
        "(orion); each step the video's motion "
        "from where the target is, wherever its reference is now (hand: imitating the hand's motion); orion with "
        "the keypoints carried by dense optical flow (flow: Farnebäck).",
        "",
        f"| task | {' | '.join(heads)} | why {args.methods[0]}'s failures failed |",
        f"| --- | {' | '.join('---' for _ in args.methods)} | --- |",
        *rows,
        "",
    ]
    if views:
        lines += [
            f"### One task filmed three ways: `{args.views}`",
            "",
            "Each video from its own camera pose (looking at the table's centre) against its own background; ORION "
            "on each video's plan, the same layouts.",
            "",
            "| camera eye (m) | background | apart from the others | orion | why the failures failed |",
            "| --- | --- | --- | --- | --- |",
            *views,
            "",
        ]
    lines += kept_notes(args.out, NOTES)
    args.out.write_text("\n".join(lines).rstrip() + "\n")
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
