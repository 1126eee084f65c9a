"""The scripted expert on LIBERO's five suites: issue 15's acceptance 2, per task, with each failure's cause.

For each suite: ``reel task expert-check SUITE --seeds N --jobs J --json`` (skipped when the work folder already
holds that suite's answer for the same seeds), then one Markdown table per suite (success rate, mean steps, and the
failures grouped by cause) into ``experiments/results/libero_experts.md``. A suite's answer is saved as it
finishes, so a run stopped midway resumes with the suites left.

    python experiments/libero_experts.py --seeds 20 --seeds90 5 --jobs 2
    python experiments/libero_experts.py --suites libero_goal --seeds 20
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
#: The heading of the notes under the tables (what moved the numbers, what falls short), which a rerun keeps.
NOTES = "## What moved the numbers, and where the expert falls short"
TARGETS = {"libero_spatial": 0.9, "libero_object": 0.9, "libero_goal": 0.9, "libero_10": 0.75, "libero_90": 0.8}


def check(suite: str, seeds: int, jobs: int, work: Path) -> dict:
    """The expert-check answer for ``suite``: from the work folder when it holds one for ``seeds``, else run."""
    saved = work / f"{suite}-seeds{seeds}.json"
    if saved.exists():
        return json.loads(saved.read_text())
    # --min-rate 0: a suite below the target is a result to tabulate, not an error
    answer = json.loads(reel("task", "expert-check", suite, "--seeds", str(seeds), "--jobs", str(jobs), "--json",
                             "--min-rate", "0", capture=True))  # fmt: skip
    work.mkdir(parents=True, exist_ok=True)
    saved.write_text(json.dumps(answer))
    return answer


def cause(failure: str) -> str:
    """A failure's message with its numbers taken out, so the same cause groups across seeds."""
    return re.sub(r"-?\d+(\.\d+)?", "N", failure)


def kept_notes(out: Path) -> list[str]:
    """The reading of the results written by a person, from :data:`NOTES` to the end of the file, kept when the
    tables are written again."""
    text = out.read_text() if out.exists() else ""
    return text[text.index(NOTES) :].splitlines() if NOTES in text else []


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
    parser.add_argument("--seeds90", type=int, help="seeds for libero_90 (its 90 tasks take 9x a 10-task suite)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--work", type=Path, default=ROOT / "experiments" / "work" / "libero_experts")
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "libero_experts.md")
    args = parser.parse_args(argv)
    seeds = {suite: args.seeds90 if suite == "libero_90" and args.seeds90 else args.seeds for suite in args.suites}
    head = ["# The scripted expert on LIBERO's suites", "",
            f"`python experiments/libero_experts.py --suites {' '.join(args.suites)} --seeds {args.seeds}"
            + (f" --seeds90 {args.seeds90}" if args.seeds90 else "") + "`: `reel task expert-check SUITE --seeds N "
            "--json` per suite. In the failures column a cause's numbers are N, so that seeds failing the same way "
            "group.", "", "| suite | tasks | seeds a task | success | target |",
            "| --- | --- | --- | --- | --- |"]  # fmt: skip
    summary, tables = [], []
    notes = kept_notes(args.out)
    for suite in args.suites:
        answer = check(suite, seeds[suite], args.jobs, args.work)
        rates = answer["success_rate"]
        mean = sum(rates.values()) / len(rates)
        mark = "meets" if mean >= TARGETS[suite] else "below"
        summary.append(f"| {suite} | {len(rates)} | {seeds[suite]} | {mean:.1%} | {TARGETS[suite]:.0%} ({mark}) |")
        tables += table(suite, answer)
        args.out.write_text("\n".join([*head, *summary, "", *tables, *notes]))  # each suite's rows once measured
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
