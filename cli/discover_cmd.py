"""``reel discover``: skills found in unsegmented demonstrations (BUDS), written beside each episode as a sidecar."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from roboreel.learn.skills.config import DiscoverConfig
from roboreel.learn.skills.discover import Discovery, discover
from roboreel.learn.skills.score import Agreement, against_expert

from .render import console, print_json, table


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    cmd = subparsers.add_parser(
        "discover",
        help="discover skills in unsegmented demonstrations and write them beside each episode",
        description="Segment every demonstration of DATA (one or more directories) in time and partition the "
        "segments into skills shared by all of them, as BUDS does (temporal agglomeration, then spectral "
        "clustering). The config's `discovery:` section says how (learn/configs/buds_kitchen.yaml); --set "
        "key=value overrides one setting. Writes <episode>.skills-<id>.mcap next to each episode, the id derived "
        "from the settings and the episodes' contents, and reel view shows it as a track of its own. Seeded: the "
        "same data, settings and seed give byte-identical sidecars. Where the scripted expert recorded the "
        "episodes, the segments are scored against its phases (<episode>.skills-expert.mcap) by the adjusted Rand "
        "index.",
    )
    cmd.add_argument("data", type=Path, nargs="+", help="the dataset directory, or several (one partition into "
                     "skills for all their demonstrations: a multitask domain's skills)")  # fmt: skip
    cmd.add_argument("--config", type=Path, required=True, help="config with a discovery: section (YAML)")
    cmd.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                     help="override a setting, e.g. discovery.max_skills=6 (repeatable)")  # fmt: skip
    cmd.add_argument("--json", action="store_true", help="print the result as JSON")
    cmd.set_defaults(run=run_discover)


def run_discover(args: argparse.Namespace) -> int:
    data = str(args.data[0]) if len(args.data) == 1 else "[" + ",".join(str(d) for d in args.data) + "]"
    config = DiscoverConfig.load(args.config, [*args.overrides, f"data={data}"])
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=True, disable=args.json) as progress:
        learned = config.discovery.features == "fusion"
        features = progress.add_task("learning the fusion model", total=config.discovery.fusion_steps, visible=learned)
        bar = progress.add_task("segmenting", total=None)
        found = discover(config, lambda: progress.advance(bar), lambda: progress.advance(features))
    written = found.write()
    agreement = against_expert(found)
    if args.json:
        print_json(_report(found, agreement, written))
        return 0
    console.print(table(f"skills discovered: run {found.run_id}", ["", ""], _rows(found, agreement, written)))
    return 0


def _report(found: Discovery, agreement: Agreement, written: list[Path]) -> dict:
    return {
        "run_id": found.run_id,
        "skills": found.skill_count,
        "demonstrations": {
            d.demonstration.episode_id: {"segments": [[a, b] for a, b in d.bounds], "skills": d.skills}
            for d in found.demonstrations
        },
        "ari": agreement.scores,
        "ari_mean": agreement.mean if agreement.scores else None,
        "ari_std": agreement.std if agreement.scores else None,
        "sidecars": [str(p) for p in written],
    }


def _rows(found: Discovery, agreement: Agreement, written: list[Path]) -> list[tuple[str, str]]:
    segments = [len(d.bounds) for d in found.demonstrations]
    steps = [b - a for d in found.demonstrations for a, b in d.bounds]
    scored = (f"{agreement.mean:.3f} ± {agreement.std:.3f} over {len(agreement.scores)} demonstrations"
              if agreement.scores else "no expert phases beside these episodes")  # fmt: skip
    if agreement.scores and agreement.without_phases:
        scored += f" ({agreement.without_phases} without)"
    return [
        ("demonstrations", str(len(found.demonstrations))),
        ("skills", str(found.skill_count)),
        ("segments a demonstration", f"{sum(segments) / len(segments):.1f}"),
        ("steps a segment", f"{sum(steps) / len(steps):.0f}"),
        ("against the expert's phases (ARI)", scored),
        ("sidecars", f"{len(written)}: {written[0].parent}/*.skills-{found.run_id}.mcap" if written else "none"),
    ]
