"""One episode (or any MCAP file) into a rerun recording: rerun's importer first, then what only we know.

``rr.log_file_from_path`` imports the file's Foxglove-typed topics as rerun archetypes
(images, calibrations as pinholes, transforms, poses, point clouds); the rest of this
package adds, on the same timelines, what it cannot know: the robot drawn from its URDF and
posed by the joint states, the TCP path, objects, metric depth, the low-dimensional series,
annotations from sidecar files. Every topic ends up in the report with how it is shown, or
why it is not.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import rerun as rr

from roboreel.schemas.codec import message_time_ns

from ..episode_reader import EpisodeReader
from . import scene, series
from .annotations import sidecars, skill_segments
from .streams import Stream

#: What rerun 0.41's MCAP importer makes of each type it understands (FIELD_NOTES.md).
IMPORTED = {
    "foxglove.CompressedImage": "image (rerun importer)",
    "foxglove.RawImage": "image (rerun importer)",
    "foxglove.CameraCalibration": "camera frustum (rerun importer)",
    "foxglove.FrameTransforms": "transforms (rerun importer)",
    "foxglove.FrameTransform": "transform (rerun importer)",
    "foxglove.PoseInFrame": "pose (rerun importer)",
    "foxglove.PosesInFrame": "poses (rerun importer)",
    "foxglove.PointCloud": "points (rerun importer)",
}
#: Types deliberately not drawn, and why.
NOT_DRAWN = {"roboreel.SimState": "simulator state: re-simulated by `reel debug --resim`, not drawn"}
DESCRIPTION = "roboreel.EpisodeInfo"  # shown as the episode's text description
#: Depth frames are sent in batches of this many, so a long episode never sits in memory whole.
DEPTH_BATCH = 256


@dataclass
class TopicReport:
    topic: str
    type_name: str
    count: int
    shown: list[str] = field(default_factory=list)
    skipped: str = ""
    source: str = ""  # the sidecar file it came from; "" for the episode itself

    @property
    def label(self) -> str:
        return f"{self.topic} ({self.source})" if self.source else self.topic


@dataclass
class EpisodeReport:
    path: Path
    name: str
    base: str  # entity path prefix of this episode ("" when it is the only one)
    robot: str | None
    topics: list[TopicReport] = field(default_factory=list)
    sidecars: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def skipped(self) -> list[TopicReport]:
        return [t for t in self.topics if t.skipped]

    def shown(self, kind: str) -> list[TopicReport]:
        """Topics shown by one of our views whose description starts with ``kind``."""
        return [t for t in self.topics if any(s.startswith(kind) for s in t.shown)]


Handler = Callable[["EpisodeLogger", Stream], str | None]


class EpisodeLogger:
    """Logs one episode into ``rec`` under ``base``."""

    def __init__(self, rec: rr.RecordingStream, path: Path, base: str, robots: dict[str, scene.RobotModel | None]):
        self.rec, self.path, self.base = rec, path, base
        self._robots = robots  # robot name -> its model, shared by the episodes of one recording
        self.robot: scene.RobotModel | None = None  # this episode's, once its metadata is read

    def entity(self, *parts: str) -> str:
        return "/".join((self.base, *parts))

    def log(self) -> EpisodeReport:
        with EpisodeReader(self.path) as reader:
            metadata = reader.metadata
            name = metadata.episode_id if metadata else self.path.name.removesuffix(".mcap")
            report = EpisodeReport(self.path, name, self.base, metadata.robot if metadata else None)
            if metadata is None:
                report.notes.append("no roboreel metadata: shown as a plain MCAP file")
            self.robot = self._robot(report)
            self.rec.log_file_from_path(self.path, entity_path_prefix=self.base or None)
            self._log_topics(reader, report)
            if metadata is not None:
                self._describe(metadata)
        for sidecar in sidecars(self.path):
            self.rec.log_file_from_path(sidecar, entity_path_prefix=self.base or None)
            with EpisodeReader(sidecar) as reader:
                self._log_topics(reader, report, source=sidecar.name)
            report.sidecars.append(sidecar)
        return report

    def _robot(self, report: EpisodeReport) -> scene.RobotModel | None:
        if report.robot is None:
            return None
        if report.robot not in self._robots:
            model = scene.RobotModel.for_robot(report.robot, "robot")  # drawn under /robot/<its URDF name>
            if model is not None:
                model.log_model(self.rec)
            self._robots[report.robot] = model
        model = self._robots[report.robot]
        if model is None:
            report.notes.append(f"no description of robot {report.robot!r}: its links are not drawn")
        return model

    def _log_topics(self, reader: EpisodeReader, report: EpisodeReport, source: str = "") -> None:
        wanted: dict[str, TopicReport] = {}
        depth: list[TopicReport] = []
        for info in reader.topics():
            topic = TopicReport(info.topic, info.type_name, info.count, source=source)
            report.topics.append(topic)
            if not info.decodable:
                topic.skipped = f"{reader.undecodable.get(info.topic, 'not decodable')}; rerun's importer keeps it raw"
                continue
            if info.type_name in IMPORTED:
                topic.shown.append(IMPORTED[info.type_name])
            if info.type_name == "foxglove.RawImage":
                depth.append(topic)
            elif info.type_name in HANDLERS and info.count:
                wanted[info.topic] = topic
            elif info.type_name == DESCRIPTION:
                topic.shown.append("description (text)")
            elif info.type_name in NOT_DRAWN:
                topic.skipped = NOT_DRAWN[info.type_name]
            elif not topic.shown:
                topic.skipped = f"no view for {info.type_name}; rerun's importer keeps the raw message"
        streams = {t: Stream(t, wanted[t].type_name) for t in wanted}
        for m in reader.messages(list(wanted), merged=False) if wanted else ():
            streams[m.topic].add(m.log_time, m.publish_time, message_time_ns(m.message), m.message)
        for topic, stream in streams.items():
            shown = HANDLERS[stream.type_name](self, stream.in_log_order())
            if shown:
                wanted[topic].shown.append(shown)
        for topic in depth:
            self._depth(reader, topic)

    def _depth(self, reader: EpisodeReader, report: TopicReport) -> None:
        """A RawImage topic holding depth becomes metric depth too (sent in batches)."""
        topic = report.topic
        batch = Stream(topic, report.type_name)
        shown = None
        for m in reader.messages(topic, merged=False):
            if not batch and m.message.encoding not in scene.DEPTH_FORMATS:
                return  # colour, not depth: the importer's image is all there is to show
            batch.add(m.log_time, m.publish_time, message_time_ns(m.message), m.message)
            if len(batch) == DEPTH_BATCH:
                shown = scene.depth_images(self.rec, self.entity(topic, "metric"), batch, first=shown is None)
                batch = Stream(topic, report.type_name)
        if batch:
            shown = scene.depth_images(self.rec, self.entity(topic, "metric"), batch, first=shown is None)
        if shown:
            report.shown.append(shown)

    def _describe(self, metadata) -> None:
        lines = [f"# {metadata.episode_id}", ""]
        lines += [f"- **{k}**: {v}" for k, v in metadata.to_record().items() if v and k != "package_versions"]
        self.rec.log(self.entity("episode"), rr.TextDocument("\n".join(lines), media_type="text/markdown"), static=True)


def _joints(view: EpisodeLogger, stream: Stream) -> str:
    shown = series.joint_series(view.rec, view.entity("plots", stream.topic), stream)
    if view.robot is not None:
        posed = view.robot.pose_joints(view.rec, view.entity(stream.topic, "tf"), stream)
        if posed:
            shown += f"; robot links posed by {len(posed)} joints"
    return shown


def _plot(fn: Callable[[rr.RecordingStream, str, Stream], str]) -> Handler:
    return lambda view, stream: fn(view.rec, view.entity("plots", stream.topic), stream)


def _in_scene(fn: Callable[[rr.RecordingStream, str, Stream], str]) -> Handler:
    return lambda view, stream: fn(view.rec, view.entity(stream.topic), stream)


HANDLERS: dict[str, Handler] = {
    "foxglove.JointStates": _joints,
    "foxglove.PoseInFrame": lambda view, stream: scene.tcp_path(view.rec, view.entity(stream.topic, "tcp"), stream),
    "roboreel.ObjectStates": _in_scene(scene.object_poses),
    "roboreel.Action": _plot(series.action_series),
    "roboreel.PolicyOutput": _plot(series.action_series),
    "roboreel.TaskStatus": _plot(series.task_series),
    "roboreel.TeleopCommand": _plot(series.teleop_series),
    "roboreel.EpisodeOutcome": _plot(series.drop_series),
    "roboreel.SkillSegment": _plot(skill_segments),
}


def log_episodes(rec: rr.RecordingStream, paths: list[Path], progress: Callable[[Path], None] = lambda p: None):
    """Log every episode into ``rec``, one entity subtree each when there are several; returns their reports."""
    robots: dict[str, scene.RobotModel | None] = {}
    scene.link_world(rec)
    reports = []
    for path in paths:
        base = "" if len(paths) == 1 else f"/{path.name.removesuffix('.mcap')}"
        reports.append(EpisodeLogger(rec, path, base, robots).log())
        progress(path)
    return reports
