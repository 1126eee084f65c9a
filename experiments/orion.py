"""ORION in simulation: one video of each task, its plan executed by the Panda in 20 layouts the video never showed.

For each task: ``reel record-video --source sim:TASK`` films the floating hand doing it (seed 0,
the 'demo' camera, none of the robot's), then ``reel imitate VIDEO --task TASK --layouts N --seed
100 --json`` builds the plan and executes it; the table says the success rate and why the
failures failed. Videos and executions are kept under ``experiments/work/orion`` and reused, so a
stopped run resumes; the notes under "## Reading" are kept.

    python experiments/orion.py --tasks pick_place_cube suite_goal/put_cube_in_basket --layouts 20
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

from common import ROOT, kept_notes, reel

from roboreel.replay.index import episodes_in

NOTES = "## Reading"
TASKS = ["pick_place_cube", "suite_goal/put_cube_in_basket", "suite_goal/put_bowl_on_plate"]


def imitated(task: str, work: Path, layouts: int, frames: int) -> dict:
    folder = work / task.replace("/", "__")
    videos = folder / "video"
    if not (videos.is_dir() and episodes_in(videos)):
        reel("record-video", "--source", f"sim:{task}", "--out", str(videos), "--frames", str(frames))
    saved = folder / f"imitate-{layouts}.json"
    if not saved.exists():
        answer = reel("imitate", str(episodes_in(videos)[0]), "--task", task, "--layouts", str(layouts), "--seed",
                      "100", "--out", str(folder / "executions"), "--json", capture=True)  # fmt: skip
        saved.write_text(answer)
    return json.loads(saved.read_text())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--tasks", nargs="+", default=TASKS)
    parser.add_argument("--layouts", type=int, default=20)
    parser.add_argument("--frames", type=int, default=60, help="frames of each video (10 a second)")
    parser.add_argument("--work", type=Path, default=ROOT / "experiments" / "work" / "orion")
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "orion.md")
    args = parser.parse_args(argv)
    rows = []
    for task in args.tasks:
        result = imitated(task, args.work, args.layouts, args.frames)
        why = Counter(la["reason"] for la in result["layouts"] if not la["success"])
        failures = "; ".join(f"{n}: {reason}" for reason, n in why.most_common()) or "-"
        successes = sum(la["success"] for la in result["layouts"])
        rows.append(f"| `{task}` | {successes} of {len(result['layouts'])} | **{result['success_rate']:.0%}** | "
                    f"{failures} |")  # fmt: skip
    lines = [
        "# ORION in simulation: one video a task, executed in new layouts",
        "",
        f"`python experiments/orion.py --tasks {' '.join(args.tasks)} --layouts {args.layouts}`: for each task one "
        f"{args.frames}-frame 128 x 128 video of the floating hand (`reel record-video --source sim:TASK`, seed 0, "
        "the 'demo' camera), then `reel imitate` in layouts with reset seeds from 100 on (the video's left out): "
        "the plan's objects localized by the robot's agentview segmentation, registered, and carried along the "
        "video's warped keypoint paths.",
        "",
        "| task | succeeded | success rate | why the others failed |",
        "| --- | --- | --- | --- |",
        *rows,
        "",
        *kept_notes(args.out, NOTES),
    ]
    args.out.write_text("\n".join(lines).rstrip() + "\n")
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
