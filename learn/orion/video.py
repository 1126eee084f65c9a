"""An RGB-D video episode read into arrays: what ORION builds its plan from.

A video episode (``reel record-video``) holds per frame a JPEG colour image, 16UC1 depth in
millimetres and, from the simulator, a segmentation image whose ids the episode's metadata
names (``segmentation_ids``: ``cube_1=2,...``); the calibration gives the intrinsics. Frames are
paired by their stamps; a video without a colour or depth stream, or without a calibration, is
refused naming the file and what it lacks.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from roboreel.replay.episode_reader import EpisodeReader
from roboreel.schemas.codec import message_time_ns
from roboreel.schemas.errors import RoboreelError

#: The demonstrator's hand among the segmentation's names (``control.video_demo.HAND_ID``).
HAND = "hand"


class VideoError(RoboreelError, ValueError):
    """A video episode ORION cannot build a plan from; the message names the file and what it lacks."""


@dataclass(frozen=True)
class Video:
    path: Path
    episode_id: str
    task: str
    stamps: np.ndarray  # (T,) ns
    rgb: np.ndarray  # (T, H, W, 3) uint8
    depth_mm: np.ndarray  # (T, H, W) uint16, 0 = no reading
    matrix: np.ndarray  # (3, 3) intrinsics
    segmentation: np.ndarray | None  # (T, H, W) int32 ids, simulation only
    ids: dict[str, int]  # object name -> its segmentation id
    seed: int = 0  # of the layout the video was filmed in (new layouts are drawn with others)

    def gray(self) -> list[np.ndarray]:
        return [cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY) for frame in self.rgb]

    def mask(self, name: str, frame: int) -> np.ndarray:
        """(H, W) bool: where object ``name`` is at ``frame``, by the simulator's segmentation."""
        if self.segmentation is None:
            raise VideoError(f"{self.path}: no segmentation stream (a real camera's video): localize its objects "
                             "with the OpenCV backend")  # fmt: skip
        if name not in self.ids:
            raise VideoError(f"{self.path}: no object {name!r} in its segmentation; it names {', '.join(self.ids)}")
        return self.segmentation[frame] == self.ids[name]


def _image(message) -> np.ndarray:
    dtype = {"16UC1": "<u2", "32SC1": "<i4", "mono16": "<u2"}[message.encoding]
    return np.frombuffer(message.data, dtype=dtype).reshape(message.height, message.width)


def read_video(path: str | Path) -> Video:
    path = Path(path)
    with EpisodeReader(path) as reader:
        topics = {t.topic for t in reader.topics()}
        meta = reader.metadata
        rgb_topic = next((t for t in sorted(topics) if t.endswith("/rgb/compressed")), None)
        if rgb_topic is None:
            raise VideoError(f"{path}: no colour stream (<prefix>/cameras/<camera>/rgb/compressed); record it with "
                             "reel record-video")  # fmt: skip
        base = rgb_topic.removesuffix("/rgb/compressed")
        for needed in ("depth", "calibration"):
            if f"{base}/{needed}" not in topics:
                raise VideoError(f"{path}: no {base}/{needed}; ORION needs depth and the intrinsics")
        calibration = next(iter(reader.messages(f"{base}/calibration"))).message
        colour = {message_time_ns(m.message): m.message for m in reader.messages(rgb_topic)}
        depth = {message_time_ns(m.message): m.message for m in reader.messages(f"{base}/depth")}
        segmentation = {}
        if f"{base}/segmentation" in topics:
            segmentation = {message_time_ns(m.message): m.message for m in reader.messages(f"{base}/segmentation")}
    stamps = sorted(set(colour) & set(depth))
    if len(stamps) < 2:
        raise VideoError(f"{path}: {len(stamps)} frame(s) with both colour and depth; a plan needs a video")
    rgb = np.stack([cv2.cvtColor(cv2.imdecode(np.frombuffer(colour[s].data, np.uint8), cv2.IMREAD_COLOR),
                                 cv2.COLOR_BGR2RGB) for s in stamps])  # fmt: skip
    extra = dict(meta.extra) if meta is not None else {}
    ids = dict(item.split("=") for item in extra.get("segmentation_ids", "").split(",") if "=" in item)
    return Video(
        path=path,
        episode_id=meta.episode_id if meta is not None else path.stem,
        task=meta.task_id if meta is not None else "",
        stamps=np.asarray(stamps, dtype=np.int64),
        rgb=rgb,
        depth_mm=np.stack([_image(depth[s]) for s in stamps]),
        matrix=np.asarray(calibration.K, dtype=np.float64).reshape(3, 3),
        segmentation=np.stack([_image(segmentation[s]) for s in stamps]) if segmentation else None,
        ids={name: int(i) for name, i in ids.items()},
        seed=int(meta.seed or 0) if meta is not None else 0,
    )
