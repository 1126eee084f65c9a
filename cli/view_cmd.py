"""``reel view``: episodes in rerun (an .rrd file, a spawned viewer, or a web viewer served from here)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import rerun as rr
from rich.progress import Progress

from roboreel.replay.episode_reader import EpisodeReadError
from roboreel.replay.view.blueprint import default_blueprint
from roboreel.replay.view.viewer import EpisodeReport, log_episodes

from .render import console, table


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    view = subparsers.add_parser(
        "view",
        help="show episodes in rerun: cameras, the robot in 3D, time series, annotations",
        description="Show episodes (or any MCAP file) in rerun. rerun's own MCAP importer brings in the "
        "Foxglove-typed topics (images, calibrations, transforms, poses, point clouds); roboreel adds the robot "
        "posed by its joint states, the TCP path, objects, metric depth and its point cloud, the time series "
        "(joints, actions, gripper, task predicates, drops) and the annotations in sidecar files "
        "(<episode>.*.mcap), all on the messages' timelines, with a default layout. Without --spawn or --serve, "
        "writes an .rrd file (open it with `rerun FILE.rrd`).",
    )
    view.add_argument("episodes", type=Path, nargs="+", metavar="EPISODE", help="episode files (.mcap)")
    where = view.add_mutually_exclusive_group()
    where.add_argument("-o", "--output", type=Path, help="write this .rrd file (default: <first episode>.rrd here)")
    where.add_argument("--spawn", action="store_true", help="open a rerun viewer on this machine")
    where.add_argument("--serve", action="store_true", help="serve a web viewer from here until Ctrl-C (over SSH)")
    view.set_defaults(run=run_view)


def run_view(args: argparse.Namespace) -> int:
    first = args.episodes[0].name.removesuffix(".mcap")
    rec = rr.RecordingStream("roboreel", recording_id=first if len(args.episodes) == 1 else None)
    output = None
    if args.spawn:
        rec.spawn()
    elif args.serve:
        rr.serve_web_viewer(connect_to=rec.serve_grpc())
    else:
        output = args.output or Path(f"{first}.rrd")
        rec.save(output)
    try:
        with Progress(console=console, transient=True) as progress:
            bar = progress.add_task("logging episodes", total=len(args.episodes))
            reports = log_episodes(rec, args.episodes, lambda _path: progress.advance(bar))
        shown = [r for r in reports if not r.error]
        if not shown:  # nothing to show: an error, and no output file left behind
            raise EpisodeReadError("; ".join(r.error for r in reports))
    except BaseException:
        _discard(rec, output)
        raise
    rec.send_blueprint(default_blueprint(shown))
    rec.flush()
    for report in shown:
        _summary(report)
    for report in reports:  # one line per file that is not shown whole
        if report.error or report.damage:
            fix = f"; `reel log recover {report.path} -o FIXED.mcap` keeps the rest"
            what = f"not shown: {report.error}" if report.error else f"damaged, shown in part: {report.damage}{fix}"
            console.print(f"[red]{report.path}[/]: {what}", soft_wrap=True)
    if output is not None:
        console.print(f"wrote {output} (open it with `rerun {output}`)")
    status = 1 if len(shown) < len(reports) or any(r.damage for r in shown) else 0
    if args.serve:
        console.print("serving the web viewer; Ctrl-C (or SIGTERM) stops it")
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt as exc:  # the serving's end, asked for (a signal, cli.stopping)
            console.print(f"stopped serving: {exc or 'interrupted'}")
    return status


def _discard(rec: rr.RecordingStream, output: Path | None) -> None:
    """Close the recording and remove the file it was writing: a failed view leaves no stub .rrd behind."""
    rec.disconnect()
    if output is not None:
        output.unlink(missing_ok=True)


def _summary(report: EpisodeReport) -> None:
    rows = [(t.label, t.type_name, f"{t.count:,}", "; ".join(t.shown) or "-", t.skipped or "") for t in report.topics]
    title = f"{report.name}: {len(report.topics) - len(report.skipped)} topics shown, {len(report.skipped)} skipped"
    console.print(table(title, ["topic", "type", "messages", "shown as", "skipped"], rows, right=["messages"]))
    for note in report.notes:
        console.print(f"note: {note}", soft_wrap=True)
    for sidecar in report.sidecars:
        console.print(f"annotations: {sidecar}")
