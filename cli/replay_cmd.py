"""``reel replay``: republish recorded episodes over Zenoh with their recorded timing."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.progress import Progress

from roboreel.replay.replayer import Replayer, ReplayOptions
from roboreel.schemas.transport import node_session

from .node_cmd import add_zenoh_arguments
from .render import console, table

#: ``--loop`` plays the episode this many times (SIGTERM or Ctrl-C stops it sooner, ``cli.stopping``).
FOREVER = 1_000_000


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    replay = subparsers.add_parser(
        "replay",
        help="republish an episode over Zenoh with its recorded timing",
        description="Republish the recorded messages of each episode over Zenoh, spaced as they were "
        "received, so any node (a viewer, a policy, a recorder) consumes the log as if it were live. "
        "The episode's own records (episode/*, recorder/*) are not republished.",
    )
    replay.add_argument("episodes", type=Path, nargs="+", metavar="EPISODE", help="episode files (.mcap)")
    pace = replay.add_mutually_exclusive_group()
    pace.add_argument("--speed", type=float, default=1.0, help="playback speed (default 1: as recorded)")
    pace.add_argument(
        "--as-fast-as-possible",
        action="store_true",
        help="no pacing; publishers block instead of dropping, so a listening recorder gets every message",
    )
    replay.add_argument("--loop", action="store_true", help="play the episodes again and again until Ctrl-C")
    replay.add_argument(
        "--topics", nargs="+", default=(), metavar="PATTERN", help="only topics matching these patterns (* and **)"
    )
    replay.add_argument("--prefix", default="", metavar="NS", help="publish under NS/<topic> instead of <topic>")
    replay.add_argument("--from", dest="start", type=float, metavar="T", help="start T seconds into the episode")
    replay.add_argument("--to", dest="end", type=float, metavar="T", help="stop T seconds into the episode")
    add_zenoh_arguments(replay)
    replay.set_defaults(run=run_replay, graceful=True)


def run_replay(args: argparse.Namespace) -> int:
    options = ReplayOptions(
        speed=args.speed,
        as_fast_as_possible=args.as_fast_as_possible,
        topics=tuple(args.topics),
        prefix=args.prefix,
        start_s=args.start,
        end_s=args.end,
    )
    session = node_session(args.zenoh_config, args.router)
    rows = []
    try:
        with Progress(console=console, transient=True) as progress:
            plays = ((loop, path) for loop in range(FOREVER if args.loop else 1) for path in args.episodes)
            for loop, path in plays:
                if args.stop.is_set():
                    break
                with Replayer(session, path, options) as replayer:
                    bar = progress.add_task(f"replaying {path.name}", total=replayer.message_count())
                    stats = replayer.run(lambda n, bar=bar: progress.advance(bar, n), stop=args.stop)
                    progress.remove_task(bar)
                rows.append((path.name, loop + 1, stats))
    finally:
        session.close()
    _summary(rows)
    if args.stop.is_set():
        console.print(f"replay {args.stop.reason}")
    return 0


def _summary(rows: list) -> None:
    def row(name: str, loop: int, s) -> tuple:
        skipped = "; ".join(f"{t} ({why})" for t, why in s.skipped.items()) or "-"
        return name, loop, f"{s.total:,}", len(s.published), f"{s.seconds:.2f}", f"{s.late_ns / 1e6:.1f}", skipped

    columns = ["episode", "loop", "messages", "topics", "seconds", "worst lateness ms", "skipped"]
    console.print(table("replayed", columns, [row(*r) for r in rows], right=columns[1:6]))
