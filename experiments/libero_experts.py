"""The scripted expert on LIBERO's five suites: issue 15's acceptance 2, per task, with each failure's cause.

For each suite: ``reel task expert-check SUITE --seeds N --jobs J --json`` (skipped when the work folder already
holds that suite's answer for the same seeds), then one Markdown table per suite (success rate, mean steps, and the
failures grouped by cause) into ``experiments/results/libero_experts.md``. A suite's answer is saved as it
finishes, so a run stopped midway resumes with the suites left.

    python experiments/libero_experts.py --seeds 20 --jobs 2
    python experiments/libero_experts.py --suites libero_90 --seeds 5
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections import Counter
from pathlib import Path

from common import ROOT, reel

SUITES = ("libero_spatial", "libero_object", "libero_goal", "libero_10", "libero_90")
#: issue 15's targets: the least success rate each suite's expert must reach
TARGETS = {"libero_spatial": 0.9, "libero_object": 0.9, "libero_goal": 0.9, "libero_10": 0.75, "libero_90": 0.8}


def check(suite: str, seeds: int, jobs: int, work: Path) -> dict:
    """The expert-check answer for ``suite``: from the work folder when it holds one for ``seeds``, else run."""
    saved = work / f"{suite}-seeds{seeds}.json"
    if saved.exists():
        return json.loads(saved.read_text())
    answer = json.loads(reel("task", "expert-check", suite, "--seeds", str(seeds), "--jobs", str(jobs), "--json",
                             capture=True))  # fmt: skip
    work.mkdir(parents=True, exist_ok=True)
    saved.write_text(json.dumps(answer))
    return answer


def cause(failure: str) -> str:
    """A failure's message with its numbers taken out, so the same cause groups across seeds."""
    return re.sub(r"-?\d+(\.\d+)?", "N", failure)


def table(suite: str, answer: dict) -> list[str]:
    runs = answer["results"]
    rates = answer["success_rate"]
    mean = sum(rates.values()) / len(rates)
    target = TARGETS[suite]
    lines = [f"## {suite}: {mean:.1%} ({'meets' if mean >= target else 'below'} the {target:.0%} target)", "",
             "| task | success | mean steps | failures (seeds: cause) |", "| --- | --- | --- | --- |"]  # fmt: skip
    for task, rate in rates.items():
        mine = [r for r in runs if r["task"] == task]
        steps = sum(r["steps"] for r in mine) / len(mine)
        causes = Counter(cause(r["failure"]) for r in mine if not r["success"])
        why = "; ".join(f"{n}: {c}" for c, n in causes.most_common()) or "-"
        lines.append(f"| {task.split('/', 1)[1]} | {rate:.0%} | {steps:.0f} | {why} |")
    return [*lines, ""]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--suites", nargs="+", default=list(SUITES), choices=SUITES)
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--work", type=Path, default=ROOT / "experiments" / "work" / "libero_experts")
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "libero_experts.md")
    args = parser.parse_args(argv)
    lines = [f"# The scripted expert on LIBERO's suites, {args.seeds} seeds a task", "",
             f"`python experiments/libero_experts.py --suites {' '.join(args.suites)} --seeds {args.seeds}` "
             f"(`reel task expert-check SUITE --seeds {args.seeds} --json` per suite). A cause's numbers are "
             "replaced by N so that seeds failing the same way group.", ""]  # fmt: skip
    for suite in args.suites:
        lines += table(suite, check(suite, args.seeds, args.jobs, args.work))
        args.out.write_text("\n".join(lines))  # each suite's table as soon as it is measured
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
