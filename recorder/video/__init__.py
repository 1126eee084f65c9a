"""RGB-D video episodes for video imitation: file and camera sources, and the capture that records any source.

``open_source("folder:take1")`` / ``FolderSource(path)`` / ``RealSenseSource()`` give a
``VideoSource``; ``record_video(source, out_dir)`` writes it as one episode. The source
vocabulary (``VideoSource``, ``SourceInfo``, ``VideoFrame``, ``Intrinsics``, ``Attachment``,
``VideoSourceError``) is defined in ``roboreel.schemas.video`` and re-exported here. The
simulated source, ``sim:TASK``, is ``SimDemonstrator`` in the control package (``video_demo``):
it needs MuJoCo and the task library, which the recorder may not import (ARCHITECTURE.md section 1).
"""

from roboreel.schemas.video import Attachment, Intrinsics, SourceInfo, VideoFrame, VideoSource, VideoSourceError

from .capture import VideoCaptureError, frame_messages, record_video
from .sources import SOURCE_FORMS, SOURCE_KINDS, FolderSource, RealSenseSource, open_source

__all__ = [
    "SOURCE_FORMS",
    "SOURCE_KINDS",
    "Attachment",
    "FolderSource",
    "Intrinsics",
    "RealSenseSource",
    "SourceInfo",
    "VideoCaptureError",
    "VideoFrame",
    "VideoSource",
    "VideoSourceError",
    "frame_messages",
    "open_source",
    "record_video",
]
