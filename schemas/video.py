"""What every RGB-D video source gives: shared by the capture (recorder) and the simulated demonstrator (control).

Video imitation learns from demonstrations that have no robot actions: a camera watches
something (a person, a phone-held scene, a simulated hand) and records colour, metric
depth and the calibration needed to lift pixels into 3-D. Every source hands the capture
the same ``VideoFrame`` (RGB, depth in integer millimetres, optional ground truth), so
``roboreel.recorder.video.record_video`` writes one episode layout whatever the camera was.

Depth travels as integer millimetres end to end (the 16UC1 convention of RGB-D drivers,
0 = no reading): a 16-bit PNG or a RealSense z16 frame is then stored bit for bit, which a
detour through float metres would not guarantee. ``roboreel.schemas.builders.depth_to_mm``
turns metric depth into that form.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .errors import RoboreelError


class VideoSourceError(RoboreelError, ValueError):
    """A source that cannot be opened or read; the message names the file and the fix."""


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of the colour image (depth is registered to it)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    distortion_model: str = "plumb_bob"
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_matrix(cls, k: np.ndarray, width: int, height: int) -> Intrinsics:
        return cls(float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]), int(width), int(height))


@dataclass(frozen=True)
class Attachment:
    """A file stored inside the episode (model XML, task spec, the export's metadata)."""

    name: str
    data: bytes
    media_type: str


@dataclass(frozen=True)
class SourceInfo:
    """What a source is, known before its first frame: it fills the episode's metadata and calibration."""

    description: str  # how the user named it: "sim:pick_place_cube", "folder:/data/take1", "realsense:0123"
    camera: str  # camera name in topics and frame ids
    intrinsics: Intrinsics
    fps: float
    prefix: str = "video"  # topic prefix, ARCHITECTURE.md section 2's <robot>
    live: bool = False  # frames arrive in real time (log_time is the wall clock) rather than replayed from files
    frame_count: int | None = None  # how many frames it will give, when known (for progress bars)
    task_id: str = ""
    language: str = ""
    seed: int = 0
    attachments: tuple[Attachment, ...] = ()
    extra: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class VideoFrame:
    stamp_ns: int  # capture time (ARCHITECTURE.md section 3)
    rgb: np.ndarray  # (H, W, 3) uint8
    depth_mm: np.ndarray  # (H, W) uint16 millimetres, 0 = no reading, registered to rgb
    camera_pose: np.ndarray | None = None  # 4x4 camera-to-world, OpenCV axes, when the source knows it
    segmentation: np.ndarray | None = None  # (H, W) int32 part ids (simulation ground truth)
    objects: Mapping[str, np.ndarray] | None = None  # name -> x, y, z, qw, qx, qy, qz in the world (ground truth)
    goal: Mapping[str, bool] | None = None  # goal predicate -> truth, when the source has a task


class VideoSource(Protocol):
    """Anything ``record_video`` can record: an info record, a frame iterator, and ``close``."""

    info: SourceInfo

    def frames(self) -> Iterator[VideoFrame]:
        """Frames in capture order; may raise midway (the capture keeps what came before)."""
        ...

    def close(self) -> None:
        """Release files, devices or renderers; called once, also after a failure."""
        ...
