"""``reel ls``: the dataset index of a directory as a table."""

from __future__ import annotations

import argparse
from pathlib import Path

import polars as pl

from roboreel.replay.index import duplicate_ids, scan, where

from .render import console, human_bytes, print_json, table


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    ls = subparsers.add_parser(
        "ls",
        help="list the episodes of a dataset directory",
        description="Index a directory of episodes (cached as index.parquet, refreshed for changed files) and "
        "print one row per episode.",
    )
    ls.add_argument("directory", type=Path)
    ls.add_argument("--where", metavar="SQL", help="filter rows with a SQL condition, e.g. \"outcome = 'success'\"")
    ls.add_argument("--json", action="store_true", help="print the rows as JSON for scripts")
    ls.add_argument("--no-cache", action="store_true", help="ignore and do not write index.parquet")
    ls.set_defaults(run=run_ls)


def run_ls(args: argparse.Namespace) -> int:
    frame = scan(args.directory, use_cache=not args.no_cache)
    if args.where:
        frame = where(frame, args.where)
    if args.json:
        print_json(frame.drop("index_version").to_dicts())
        return 0
    rows = [
        (
            r["episode_id"],
            Path(r["path"]).name,
            r["task_id"],
            r["source"],
            r["outcome"],
            f"{r['duration_s'] or 0:.1f}",
            r["messages"],
            human_bytes(r["size_bytes"]),
            r["status"],
        )
        for r in frame.iter_rows(named=True)
    ]
    console.print(
        table(
            f"{args.directory}: {len(frame)} episode file(s)",
            ["episode", "file", "task", "source", "outcome", "duration (s)", "messages", "size", "status"],
            rows,
            right=["duration (s)", "messages", "size"],
        )
    )
    for r in frame.filter(pl.col("status") != "ok").iter_rows(named=True):
        note = r["error"] or "no roboreel.episode metadata"
        console.print(f"[yellow]{r['status']}[/] {r['path']}: {note}", soft_wrap=True)
    for episode_id, paths in duplicate_ids(frame).items():
        for path in paths:
            others = ", ".join(Path(p).name for p in paths if p != path)
            console.print(
                f"[yellow]duplicate[/] {path}: episode id {episode_id!r} is also claimed by {others}; "
                "keep one, or give the copies ids of their own",
                soft_wrap=True,
            )
    if len(frame):
        by_outcome = frame.group_by("outcome").len().sort("outcome")
        summary = ", ".join(f"{o or 'none'}: {n}" for o, n in by_outcome.iter_rows())
        total = frame.select(pl.col("duration_s").sum(), pl.col("size_bytes").sum()).row(0)
        console.print(f"outcomes: {summary}; total {total[0] or 0:.1f} s, {human_bytes(total[1])}")
    return 0
