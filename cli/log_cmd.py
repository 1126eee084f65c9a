"""``reel log``: look inside one episode file, check it, recover it."""

from __future__ import annotations

import argparse
from pathlib import Path

from roboreel.replay.check import check_episode
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.recover import recover

from .render import console, human_bytes, print_json, table


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    log = subparsers.add_parser(
        "log",
        help="inspect, check and recover one episode file",
        description="Inspect, check and recover one MCAP episode (or any MCAP file).",
    )
    sub = log.add_subparsers(dest="log_command", metavar="COMMAND", required=True)

    info = sub.add_parser(
        "info",
        help="metadata, topics (type, count, rate, span) and attachments",
        description="Show an episode's metadata, its topics with types, counts, rates and time "
        "spans, and its attachments. Foreign MCAP files show what can be shown.",
    )
    info.add_argument("file", type=Path, help="an .mcap episode, a .mcap.part left by a crash, or any MCAP file")
    info.add_argument("--json", action="store_true", help="print machine-readable JSON")
    info.set_defaults(run=run_info)

    check = sub.add_parser(
        "check",
        help="verify structure and roboreel metadata; non-zero exit on problems",
        description="Verify MCAP structure (summary, chunk CRCs, decodable messages) and roboreel "
        "metadata (episode record, topic types). Exits 1 when any error is found.",
    )
    check.add_argument("files", type=Path, nargs="+", metavar="FILE", help="episode files (e.g. DIR/*.mcap)")
    check.add_argument("--json", action="store_true", help="print the problems as JSON (one object per file)")
    check.add_argument("--strict", action="store_true", help="treat warnings as errors")
    check.set_defaults(run=run_check)

    rec = sub.add_parser(
        "recover",
        help="turn a .part file left by a killed recorder, or a damaged episode, into a valid episode",
        description="Recover every message of the intact chunks of a .part file (or of a damaged episode) into a "
        "valid episode, wherever the damage is, and say exactly what was lost. The source file is left untouched.",
    )
    rec.add_argument("file", type=Path, help="the .mcap.part file")
    rec.add_argument("-o", "--output", type=Path, help="output path (default: the name without .part)")
    rec.add_argument("--force", action="store_true", help="overwrite the output if it exists")
    rec.add_argument("--json", action="store_true", help="print the report as JSON")
    rec.set_defaults(run=run_recover)


def run_info(args: argparse.Namespace) -> int:
    with EpisodeReader(args.file) as reader:
        topics = reader.topics()
        meta = reader.metadata
        start, end = reader.time_span
        attachments = reader.attachments()
        damage = reader.damage
        if args.json:
            print_json(
                {
                    "path": str(args.file),
                    "size_bytes": args.file.stat().st_size,
                    "indexed": reader.indexed,
                    "episode": meta.to_record() if meta else None,
                    "messages": reader.message_count,
                    "start_ns": start,
                    "end_ns": end,
                    "topics": [
                        {
                            "topic": t.topic,
                            "type": t.type_name,
                            "count": t.count,
                            "rate_hz": round(t.rate_hz, 3),
                            "start_ns": t.start_ns,
                            "end_ns": t.end_ns,
                            "decodable": t.decodable,
                        }
                        for t in topics
                    ],
                    "attachments": [
                        {"name": n, "media_type": m, "size_bytes": len(d)} for n, (m, d) in attachments.items()
                    ],
                    "undecodable": reader.undecodable,
                    "damage": None if damage is None or damage.complete else damage.error,
                }
            )
            return 0
    console.print(
        f"[bold]{args.file}[/]  {human_bytes(args.file.stat().st_size)}, {reader.message_count} messages, "
        f"{(end - start) / 1e9:.2f} s"
    )
    if meta is None:
        console.print("not a roboreel episode: no roboreel.episode metadata (read-only view of a foreign MCAP)")
    else:
        fields = meta.to_record()
        console.print(table("episode", ["field", "value"], [(k, v) for k, v in fields.items() if v not in ("", "{}")]))
    console.print(
        table(
            "topics",
            ["topic", "type", "messages", "rate (Hz)", "span (s)"],
            [
                (
                    t.topic,
                    t.type_name + ("" if t.decodable else "  (not decodable)"),
                    t.count,
                    f"{t.rate_hz:.1f}",
                    f"{t.duration_s:.2f}",
                )
                for t in topics
            ],
            right=["messages", "rate (Hz)", "span (s)"],
        )
    )
    if attachments:
        console.print(
            table(
                "attachments",
                ["name", "media type", "size"],
                [(n, m, human_bytes(len(d))) for n, (m, d) in attachments.items()],
            )
        )
    for topic, why in reader.undecodable.items():
        console.print(f"[yellow]skipped[/] {topic}: {why}")
    for bad in damage.bad_chunks if damage is not None else ():
        console.print(f"[red]skipped a damaged chunk[/] at {bad.describe()}", soft_wrap=True)
    if damage is not None and not damage.complete:
        console.print(f"[red]incomplete file[/]: {damage.error}; run `reel log recover {args.file}`")
    elif not reader.indexed:
        console.print(f"[yellow]no summary section[/]: run `reel log recover {args.file}` to index it")
    return 0


def run_check(args: argparse.Namespace) -> int:
    results = []
    for path in args.files:
        problems = check_episode(path)
        failing = [p for p in problems if p.severity == "error" or args.strict]
        results.append((path, problems, failing))
    if args.json:
        reports = [{"path": str(f), "ok": not bad, "problems": [p.as_dict() for p in ps]} for f, ps, bad in results]
        print_json(reports[0] if len(reports) == 1 else reports)
        return 1 if any(bad for _, _, bad in results) else 0
    for path, problems, failing in results:
        if problems:
            console.print(
                table(
                    f"{path}: {len(problems)} problem(s)",
                    ["severity", "where", "problem", "fix"],
                    [(p.severity, p.where, p.what, p.fix) for p in problems],
                )
            )
        console.print(f"{path}: " + ("[red]FAILED[/]" if failing else "[green]OK[/]"))
    failed = sum(bool(bad) for _, _, bad in results)
    if len(results) > 1:
        console.print(f"{len(results) - failed} of {len(results)} files OK")
    return 1 if failed else 0


def run_recover(args: argparse.Namespace) -> int:
    report = recover(args.file, args.output, overwrite=args.force)
    if args.json:
        print_json(
            {
                "source": str(report.source),
                "output": str(report.output),
                "kept_messages": report.kept_messages,
                "lost_messages": report.lost_messages,
                "lost_messages_exact": report.lost_exact,
                "lost_bytes": report.lost_bytes,
                "chunks": report.chunks,
                "skipped": [
                    {"offset": b.offset, "length": b.length, "messages": b.messages, "why": b.why}
                    for b in report.skipped
                ],
                "was_complete": report.was_complete,
            }
        )
        return 0
    console.print(report.summary())
    console.print(f"the original is kept at {report.source}; delete it once you have checked {report.output}")
    return 0
