"""``reel record-video``: record an RGB-D video episode (rgb + depth + calibration, no actions)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from roboreel.recorder import video as recorder_video
from roboreel.recorder.video import VideoCaptureError, VideoSource, VideoSourceError, record_video
from roboreel.replay.episode_reader import EpisodeReader

from .render import console, errors, human_bytes, table

BACKGROUNDS = ("checker", "dark", "plain", "wood")  # control/video_scenery.py's (not imported: it loads MuJoCo)

SOURCE_FORMS = f"sim:TASK | {recorder_video.SOURCE_FORMS}"


def open_video_source(
    text: str,
    *,
    frames: int | None = None,
    fps: float | None = None,
    image_size: int = 128,
    seed: int = 0,
    camera: dict | None = None,
) -> VideoSource:
    """The source ``text`` names: ``sim:TASK`` is the simulated demonstrator, the rest ``recorder.video``'s sources.

    ``frames``: the simulated demonstration is paced to fill that many frames (default 60
    at 10 fps); a folder gives all of its frames and a camera streams until stopped. ``camera``: the simulated
    demonstrator's ``camera_eye``, ``camera_target`` and ``scenery`` (its defaults where not given).
    """
    kind, _, task = text.partition(":")
    if kind == "sim":
        if not task:
            raise VideoSourceError(f"{text!r}: name the task, e.g. sim:pick_place_cube (reel task list lists them)")
        from roboreel.control.video_demo import SimDemonstrator  # imports MuJoCo and the task library: only when asked

        filmed = {k: v for k, v in (camera or {}).items() if v is not None}
        return SimDemonstrator(task, frames=frames or 60, fps=fps or 10.0, image_size=image_size, seed=seed, **filmed)
    if kind not in recorder_video.SOURCE_KINDS:
        raise VideoSourceError(f"unknown video source {text!r}; use {SOURCE_FORMS}")
    return recorder_video.open_source(text, fps=fps)


def _int_in(low: int, high: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer in [low, high], so a bad value is a usage error before any source opens."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low or (high is not None and value > high):
            bounds = f"between {low} and {high}" if high is not None else f"at least {low}"
            raise argparse.ArgumentTypeError(f"{value}: must be {bounds}")
        return value

    return parse


def _point(text: str) -> tuple[float, float, float]:
    """An argparse type: X,Y,Z in metres."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: a point X,Y,Z in metres, e.g. 0.45,0.62,1.22")
    return values  # type: ignore[return-value]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    video = subparsers.add_parser(
        "record-video",
        help="record an RGB-D video episode (rgb, depth, calibration; no actions) for video imitation",
        description=(
            "Record one video episode into --out: JPEG colour, 16-bit millimetre depth and the camera "
            "calibration, plus ground truth where the source has it (object poses, goal predicates, "
            "segmentation and camera pose in simulation). Sources: "
            "sim:TASK, a floating hand performing TASK's placement goals seen by a 'demo' camera; "
            "folder:PATH, exported frames (rgb/N.jpg|png, depth/N.png|npy in mm|m, and intrinsics.json "
            "or Record3D's metadata.json); realsense[:SERIAL], a live Intel RealSense (pip install "
            "pyrealsense2), recording until --frames or Ctrl-C."
        ),
    )
    video.add_argument("--source", required=True, metavar="SOURCE", help=SOURCE_FORMS)
    video.add_argument("--out", required=True, type=Path, metavar="DIR", help="dataset directory for the episode")
    video.add_argument(
        "--frames",
        type=_int_in(1),
        metavar="N",
        help="frames to record (sim: the demonstration is paced to fill them, default 60; "
        "folder: the first N, default all; realsense: default until Ctrl-C)",
    )
    video.add_argument(
        "--fps", type=float, metavar="F", help="frame rate (sim default 10; overrides a folder's; realsense default 30)"
    )
    video.add_argument("--image-size", type=int, default=128, metavar="PX", help="sim: square image size (default 128)")
    video.add_argument("--seed", type=int, default=0, help="sim: seed of the initial layout (default 0)")
    video.add_argument("--camera-eye", type=_point, metavar="X,Y,Z",
                       help="sim: where the camera stands, world metres (default: front right of the table, or front "
                       "left where the front right's view of the task's objects is blocked); a point starting with a "
                       "minus goes after an equals sign: --camera-eye=-0.04,-0.7,1.5")  # fmt: skip
    video.add_argument("--camera-target", type=_point, metavar="X,Y,Z",
                       help="sim: the point the camera looks at (default: the table's centre)")  # fmt: skip
    video.add_argument("--background", choices=sorted(BACKGROUNDS), default="plain",
                       help="sim: the table's texture, the walls and the light the video is filmed against; the "
                       "robot's scene is not changed (default plain: the robot's own)")  # fmt: skip
    video.add_argument(
        "--jpeg-quality", type=_int_in(1, 100), default=90, metavar="Q", help="JPEG quality 1-100 (default 90)"
    )
    video.add_argument("--episode-id", metavar="ID", help="episode id (default: video-<date>-<time>-<random>)")
    video.set_defaults(run=run_record_video)


def _summary(path: Path, rgb_topic: str) -> list[tuple[str, object]]:
    with EpisodeReader(path) as reader:
        meta = reader.metadata
        info = next((t for t in reader.topics() if t.topic == rgb_topic), None)
    frames, seconds = (info.count, info.duration_s) if info else (0, 0.0)
    return [
        ("frames", frames),
        ("duration", f"{seconds:.2f} s"),
        ("outcome", meta.outcome if meta else "unknown"),
        ("size", human_bytes(path.stat().st_size)),
        ("file", path),
    ]


def run_record_video(args: argparse.Namespace) -> int:
    camera = {"camera_eye": args.camera_eye, "camera_target": args.camera_target, "scenery": args.background}
    source = open_video_source(
        args.source, frames=args.frames, fps=args.fps, image_size=args.image_size, seed=args.seed, camera=camera
    )
    info = source.info
    total = args.frames or info.frame_count
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    failure: VideoCaptureError | None = None
    with Progress(*columns, console=console, transient=True) as progress:
        bar = progress.add_task(f"recording {info.description}", total=total)
        try:
            path = record_video(
                source,
                args.out,
                episode_id=args.episode_id,
                max_frames=args.frames,
                jpeg_quality=args.jpeg_quality,
                progress=lambda n: progress.update(bar, completed=n),
            )
        except VideoCaptureError as exc:
            failure, path = exc, exc.path
    rows = _summary(path, f"{info.prefix}/cameras/{info.camera}/rgb/compressed")
    console.print(table(f"video episode from {info.description}", ["", "value"], rows))
    if failure is not None:
        errors.print(f"reel: error: {failure}", soft_wrap=True)
        return 1
    return 0
