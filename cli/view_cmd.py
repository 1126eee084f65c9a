"""``reel view``: episodes in rerun (an .rrd file, a spawned viewer, or a web viewer served from here)."""

from __future__ import annotations

import argparse
from contextlib import ExitStack
from pathlib import Path

import rerun as rr
from rich.progress import Progress

from roboreel.replay.episode_reader import EpisodeReadError
from roboreel.replay.view.blueprint import default_blueprint
from roboreel.replay.view.live import LiveView
from roboreel.replay.view.serving import GRPC_PORT, LOOPBACK, WEB_PORT, ServedViewer
from roboreel.replay.view.viewer import EpisodeReport, log_episodes
from roboreel.schemas.errors import RoboreelError
from roboreel.schemas.transport import node_session

from .render import console, table
from .zenoh_options import add_zenoh_arguments


class _Lasting(argparse.Action):
    """A flag that makes the command run until it is stopped: signals then ask it to stop (``cli.stopping``)
    rather than interrupt it; a view of files that ends by itself stays interruptible."""

    def __init__(self, option_strings: list[str], dest: str, **kwargs) -> None:
        super().__init__(option_strings, dest, nargs=0, default=False, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        setattr(namespace, self.dest, True)
        namespace.graceful = True


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    view = subparsers.add_parser(
        "view",
        help="show episodes in rerun, or a robot's topics live: cameras, the robot in 3D, time series, annotations",
        description="Show episodes (or any MCAP file) in rerun. rerun's own MCAP importer brings in the "
        "Foxglove-typed topics (images, calibrations, transforms, poses, point clouds); roboreel adds the robot "
        "posed by its joint states, the TCP path, objects, metric depth and its point cloud, the time series "
        "(joints, actions, gripper, task predicates, operator input) and the annotations in sidecar files "
        "(<episode>.*.mcap), all on the messages' timelines, with a default layout. With --live, shows a robot's "
        "topics as they happen (through `reel router`), with the same entities and layout, until Ctrl-C. Without "
        "--spawn or --serve, writes an .rrd file (open it with `rerun FILE.rrd`).",
    )
    view.add_argument("episodes", type=Path, nargs="*", metavar="EPISODE", help="episode files (.mcap)")
    view.add_argument("--live", action=_Lasting, help="show a robot's topics live instead of episode files")
    view.add_argument("--robot", default="panda", help="with --live: the robot whose topics are shown")
    where = view.add_mutually_exclusive_group()
    where.add_argument("-o", "--output", type=Path, help="write this .rrd file (default: <first episode>.rrd here)")
    where.add_argument("--spawn", action="store_true", help="open a rerun viewer on this machine")
    where.add_argument(
        "--serve", action=_Lasting, help="serve a web viewer from here until Ctrl-C (on loopback: over SSH)"
    )
    view.add_argument(
        "--bind", default=LOOPBACK, metavar="ADDR", help=f"with --serve: the address to listen on (default {LOOPBACK})"
    )
    view.add_argument("--grpc-port", type=int, default=GRPC_PORT, help=f"with --serve: rerun's data port ({GRPC_PORT})")
    view.add_argument(
        "--web-port", type=int, default=WEB_PORT, help=f"with --serve: the web viewer's port ({WEB_PORT})"
    )
    add_zenoh_arguments(view)
    view.set_defaults(run=run_view)


def show(
    rec: rr.RecordingStream, where: str | Path, stack: ExitStack, server: ServedViewer | None = None
) -> Path | None:
    """Send the recording ``where`` it is shown: ``spawn`` (a viewer here), ``serve`` (``server``, by default on
    loopback with rerun's ports) or an .rrd file; returns the file, if that is where."""
    if where == "spawn":
        rec.spawn()
    elif where == "serve":
        server = server or ServedViewer()
        server.start()
        stack.callback(server.close)
        rec.connect_grpc(server.grpc_url)
        console.print(f"web viewer: {server.web_url}", soft_wrap=True)
    else:
        rec.save(where)
        return Path(where)
    return None


def _open(args: argparse.Namespace, rec: rr.RecordingStream, default_output: Path, stack: ExitStack) -> Path | None:
    where = "spawn" if args.spawn else "serve" if args.serve else args.output or default_output
    return show(rec, where, stack, ServedViewer(args.bind, args.grpc_port, args.web_port))


def run_view(args: argparse.Namespace) -> int:
    if args.live == bool(args.episodes):
        raise RoboreelError("`reel view` shows EPISODE files or, with --live, a robot's topics: name one of them")
    with ExitStack() as stack:
        return _live(args, stack) if args.live else _files(args, stack)


def _files(args: argparse.Namespace, stack: ExitStack) -> int:
    first = args.episodes[0].name.removesuffix(".mcap")
    rec = rr.RecordingStream("roboreel", recording_id=first if len(args.episodes) == 1 else None)
    output = _open(args, rec, Path(f"{first}.rrd"), stack)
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
        args.stop.wait()
        console.print(f"stopped serving: {args.stop.reason}")
    return status


def _live(args: argparse.Namespace, stack: ExitStack) -> int:
    """The viewer node on its own: connected to the router, until a signal stops it."""
    session = node_session(args.zenoh_config, args.router)
    stack.callback(session.close)
    rec = rr.RecordingStream("roboreel", recording_id=f"live-{args.robot}")
    output = _open(args, rec, Path(f"live-{args.robot}.rrd"), stack)
    stack.callback(rec.disconnect)  # after the flush: an .rrd file is closed (its footer written)
    stack.callback(rec.flush)
    console.print(f"showing {args.robot}/** and teleop/** live; Ctrl-C (or SIGTERM) stops it")
    summary = LiveView(session, rec, args.robot).run(args.stop)
    console.print(f"{summary.describe()}; {args.stop.reason or 'stopped'}")
    if output is not None:
        console.print(f"wrote {output} (open it with `rerun {output}`)")
    return 0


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
