"""Writing one RGB-D video episode from any source (ARCHITECTURE.md sections 2-4).

A video episode has no actions: per frame it holds the colour image as JPEG, depth as
16UC1 millimetres, and whatever ground truth the source knows (camera pose as ``tf``,
object poses, goal predicates, segmentation), with the calibration at the start and once
per second, so a reader that seeks into the middle finds intrinsics within a second.
The topics are the robot's camera topics under the source's prefix (``video/cameras/demo/
rgb/compressed``), so every tool that reads a robot camera reads a video episode too.

Nothing captured is lost to a bad source: when a source raises midway, the frames
before the failure are written, the episode is closed with outcome ``failure`` and the
reason, and only then does the error reach the caller. Ctrl-C ends a recording the
normal way: the episode is kept with outcome ``unknown``.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
from google.protobuf.message import Message

from roboreel.recorder.episode_writer import EpisodeWriteError, EpisodeWriter
from roboreel.schemas import builders
from roboreel.schemas.episode_meta import EpisodeMetadata, new_episode_id
from roboreel.schemas.errors import RoboreelError
from roboreel.schemas.video import SourceInfo, VideoFrame, VideoSource, VideoSourceError

CALIBRATION_PERIOD_NS = 1_000_000_000
#: Called after each frame is written, with the number written so far.
Progress = Callable[[int], None]


class VideoCaptureError(RoboreelError, RuntimeError):
    """The source failed midway; ``path`` is the closed episode holding the ``frames`` captured before."""

    def __init__(self, message: str, path: Path, frames: int) -> None:
        super().__init__(message)
        self.path = path
        self.frames = frames


def calibration_message(info: SourceInfo, stamp: int) -> Message:
    """Foxglove CameraCalibration, filled as the robot's cameras fill it (K row-major, R identity, P = [K | 0])."""
    i = info.intrinsics
    return builders.calibration(
        info.camera,
        i.matrix,
        i.width,
        i.height,
        stamp,
        distortion_model=i.distortion_model,
        distortion=i.distortion,
    )


def _check_frame(info: SourceInfo, frame: VideoFrame) -> None:
    """A frame that disagrees with the calibration would be silently wrong forever after: refuse it."""
    size = (info.intrinsics.height, info.intrinsics.width)
    if frame.rgb.shape != (*size, 3) or frame.rgb.dtype != np.uint8:
        raise VideoSourceError(
            f"{info.description} gave an RGB frame of {frame.rgb.shape} {frame.rgb.dtype}; "
            f"its calibration says ({size[0]}, {size[1]}, 3) uint8"
        )
    if frame.depth_mm.shape != size or frame.depth_mm.dtype != np.uint16:
        raise VideoSourceError(
            f"{info.description} gave a depth frame of {frame.depth_mm.shape} {frame.depth_mm.dtype}; "
            f"its calibration says {size} uint16 millimetres"
        )


def frame_messages(info: SourceInfo, frame: VideoFrame, jpeg_quality: int) -> Iterator[tuple[str, Message]]:
    """(topic, message) for one frame: JPEG RGB, 16UC1 depth, and the ground truth the frame carries."""
    _check_frame(info, frame)
    camera, stamp = info.camera, frame.stamp_ns
    base = f"{info.prefix}/cameras/{camera}"
    yield f"{base}/rgb/compressed", builders.jpeg_image(camera, frame.rgb, stamp, jpeg_quality)
    yield f"{base}/depth", builders.raw_image(camera, frame.depth_mm.astype("<u2", copy=False), "16UC1", stamp)
    if frame.segmentation is not None:
        segmentation = frame.segmentation.astype("<i4", copy=False)
        yield f"{base}/segmentation", builders.raw_image(camera, segmentation, "32SC1", stamp)
    if frame.camera_pose is not None:
        yield f"{info.prefix}/tf", builders.frame_transforms(builders.WORLD_FRAME, {camera: frame.camera_pose}, stamp)
    if frame.objects is not None:
        yield f"{info.prefix}/object_states", builders.object_states(frame.objects, stamp)
    if frame.goal is not None:
        yield f"{info.prefix}/task_status", builders.task_status(info.task_id, frame.goal, stamp)


def _outcome(last: VideoFrame | None) -> tuple[str, str]:
    """Success or failure where the source knows the goal; unknown for footage that has none."""
    if last is None:
        return "failure", "the source gave no frames"
    if last.goal is None:
        return "unknown", ""
    missed = [predicate for predicate, value in last.goal.items() if not value]
    return ("failure", f"goal not reached: {', '.join(missed)}") if missed else ("success", "")


def record_video(
    source: VideoSource,
    out_dir: str | Path,
    *,
    episode_id: str | None = None,
    max_frames: int | None = None,
    jpeg_quality: int = 90,
    progress: Progress | None = None,
) -> Path:
    """Record ``source`` (at most ``max_frames`` frames) as one episode in ``out_dir``; returns its path.

    The source is closed when this returns. A source error midway raises VideoCaptureError
    after the episode is closed (outcome failure, with the reason); the error carries its path.
    """
    info = source.info
    metadata = EpisodeMetadata(
        episode_id=episode_id or new_episode_id("video"),
        task_id=info.task_id,
        language_instruction=info.language,
        robot=info.prefix,
        source="video",
        seed=info.seed,
        extra={"video_source": info.description, "camera": info.camera, "fps": f"{info.fps:g}", **info.extra},
    )
    try:
        writer = EpisodeWriter(out_dir, metadata)
    except BaseException:
        source.close()
        raise
    count, last = 0, None
    with writer:
        try:
            for attachment in info.attachments:
                writer.attach(attachment.name, attachment.data, attachment.media_type)
            calibration_topic = f"{info.prefix}/cameras/{info.camera}/calibration"
            next_calibration = None
            for frame in itertools.islice(source.frames(), max_frames):
                # Replayed sources (files, simulation) are received "when" they were captured; live ones now.
                log_time = None if info.live else frame.stamp_ns
                if next_calibration is None or frame.stamp_ns >= next_calibration:
                    writer.write(calibration_topic, calibration_message(info, frame.stamp_ns), log_time=log_time)
                    next_calibration = frame.stamp_ns + CALIBRATION_PERIOD_NS
                for topic, message in frame_messages(info, frame, jpeg_quality):
                    writer.write(topic, message, log_time=log_time)
                count, last = count + 1, frame
                if progress is not None:
                    progress(count)
        except KeyboardInterrupt:
            return writer.close("unknown", reason=f"stopped by the operator after {count} frames")
        except EpisodeWriteError:
            raise  # the file itself failed: nothing more can be written to it
        except Exception as exc:
            path = writer.close("failure", reason=f"{type(exc).__name__}: {exc}")
            raise VideoCaptureError(
                f"{info.description} failed after {count} frames: {exc}; "
                f"the frames before it are kept in {path} (outcome failure)",
                path,
                count,
            ) from exc
        finally:
            source.close()
        outcome, reason = _outcome(last)
        return writer.close(outcome, reason=reason)
