"""One episode (or any MCAP file) into a rerun recording: rerun's importer first, then what only we know.

rerun's own MCAP importer (``importer.py``) brings in the file's Foxglove-typed topics as
rerun archetypes (images, calibrations as pinholes, transforms, poses, point clouds) and
depth as metric depth; the rest of this package adds, on the same timelines, what it cannot
know: the robot drawn from its URDF and posed by the joint states, the TCP path, objects, the
low-dimensional series, annotations from sidecar files. Every topic ends up in the report
with how it is shown, or why it is not.

A damaged file (a chunk that fails its CRC, a cut record, a broken summary) is checked before
it is imported: what is readable is shown, from a recovered copy of its intact chunks (rerun's
importer may stop at, or loop on, damage), and the report names what was skipped. A file that
cannot be shown at all is a report with its ``error``, so the others are still shown.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow.compute as pc
import rerun as rr
from rerun.chunk import Chunk

from roboreel.schemas.errors import RoboreelError

from ..episode_reader import EpisodeReader, EpisodeReadError, cannot_open
from ..recover import recover
from ..salvage import DATA_CRC_FAILS, FileDamage, IndexCheck, Segment, check_file
from . import scene, series
from .annotations import plan_graphs, sidecars, skill_segments
from .geometry import WorldModel
from .importer import Importer, ImportPlan, topic_entity
from .streams import Stream, groups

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
    "foxglove.Log": "text log (rerun importer)",
}
#: Types deliberately not drawn, and why.
NOT_DRAWN = {"roboreel.SimState": "simulator state: re-simulated by `reel debug --resim`; no moving fixture to pose"}
DESCRIPTION = "roboreel.EpisodeInfo"  # shown as the episode's text description
#: Stretches of log time a checked file is imported in: the first waits for its own chunks' checks only.
STRETCHES = 4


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

    @property
    def plots(self) -> str:
        """Where our plots of it go under the episode's entity: ``plots/<topic>``, and for a sidecar's topic
        ``plots/<topic>/<what>`` (``.../skills-expert``), so that two sidecars of one topic are two tracks."""
        what = self.source.split(".", 1)[1].removesuffix(".mcap") if self.source else ""
        return "plots" + topic_entity(self.topic) + (f"/{rr.escape_entity_path_part(what)}" if what else "")


@dataclass
class EpisodeReport:
    path: Path
    name: str
    base: str  # entity path prefix of this episode ("" when it is the only one)
    robot: str | None
    topics: list[TopicReport] = field(default_factory=list)
    sidecars: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    damage: str = ""  # what of the file could not be shown (skipped chunks, a cut end, a broken summary)
    error: str = ""  # why the file could not be shown at all

    @property
    def skipped(self) -> list[TopicReport]:
        return [t for t in self.topics if t.skipped]


Handler = Callable[["EpisodeLogger", Stream], str | None]


class EpisodeLogger:
    """Logs one episode into ``rec`` under ``base``."""

    def __init__(self, rec: rr.RecordingStream, path: Path, base: str, robots: dict[str, scene.RobotModel | None]):
        self.rec, self.path, self.base = rec, path, base
        self._robots = robots  # robot name -> its model, shared by the episodes of one recording
        self.robot: scene.RobotModel | None = None  # this episode's, once its metadata is read
        self.world: WorldModel | None = None  # its MuJoCo model, when it carries one: the world's geometry
        self.streams: dict[str, Stream | None] = {}  # the topics we draw more of, by topic, once imported
        self._wanted: dict[str, TopicReport] = {}  # the file's topics being drawn, by topic

    def plots(self, topic: str) -> str:
        """The entity our plots of ``topic`` (of the file being drawn) go under (``TopicReport.plots``)."""
        return f"{self.base}/{self._wanted[topic].plots}"

    def entity(self, *parts: str) -> str:
        return "/".join((self.base, *parts))

    def log(self) -> EpisodeReport:
        with self._readable() as (readable, damage, check):
            with EpisodeReader(readable) as reader:  # the summary only: metadata and the topic table
                metadata = reader.metadata
                name = metadata.episode_id if metadata else self.path.name.removesuffix(".mcap")
                report = EpisodeReport(self.path, name, self.base, metadata.robot if metadata else None)
                if metadata is None:
                    report.notes.append("no roboreel metadata: shown as a plain MCAP file")
                planned = self._plan(reader, report)
                plan = ImportPlan.of(reader, list(planned))
                self.world = WorldModel.from_attachments(reader.attachments(), report.notes)
            importer = self._start(readable, plan, check.segments if check is not None else None)
            self.robot = self._robot(report)  # while the file is being imported
            chunks = importer.wait()
            if importer.stopped is not None:  # a chunk failed its check on the way: the rest from what is intact
                damage, rest = self._rest(importer.stopped, plan)
                chunks = {topic: chunks[topic] + more for topic, more in rest.wait().items()}
            if damage is not None:
                report.damage = damage.describe()
            elif check is not None and check.damaged_between_chunks():  # every chunk is intact, and shown
                report.damage = DATA_CRC_FAILS
            self._finish(chunks, plan, planned, report.topics)
        if metadata is not None:
            self._describe(metadata)
        for sidecar in sidecars(self.path):
            with EpisodeReader(sidecar) as reader:
                planned = self._plan(reader, report, source=sidecar.name)
                plan = ImportPlan.of(reader, list(planned))
            topics = [t for t in report.topics if t.source == sidecar.name]
            self._finish(self._start(sidecar, plan).wait(), plan, planned, topics)
            report.sidecars.append(sidecar)
        return report

    @contextmanager
    def _readable(self) -> Iterator[tuple[Path, FileDamage | None, IndexCheck | None]]:
        """The file to import, what is known to be wrong with it, and the check of it by its index, whose stretches
        it is imported in.

        Most files' own index vouches for them: they are checked (by their data section's CRC, or chunk by chunk)
        while the first stretches are imported (a stretch waits for its own chunks). A file without one is read
        whole first, and shown from a recovered copy of its intact chunks when it is damaged."""
        try:
            with open(self.path, "rb") as f:
                check = IndexCheck.by_index(f, stretches=STRETCHES)
                if check is not None:
                    with check:
                        yield self.path, None, check
                    return
                damage = check_file(f)
        except OSError as exc:
            raise EpisodeReadError(exc.errno, cannot_open(self.path, exc)) from exc
        end = damage.end
        if end.error and end.good_bytes <= 8:  # not an MCAP file at all
            raise EpisodeReadError(f"{self.path}: {end.error}")
        if not (end.bad_chunks or end.cut or not damage.summary_ok or not damage.data_ok):
            yield self.path, None, None
            return
        with self._recovered() as copy:
            yield copy, damage, None

    @contextmanager
    def _recovered(self) -> Iterator[Path]:
        """A copy of the file's intact chunks, for rerun's importer: it may stop at, or loop on, damage."""
        with tempfile.TemporaryDirectory(prefix="reel-view-") as tmp:
            yield recover(self.path, Path(tmp) / self.path.name).output

    def _rest(self, stopped: Segment, plan: ImportPlan) -> tuple[FileDamage, Importer]:
        """What is wrong with the file, and the import of what is intact of it from the stretch ``stopped`` on (its
        copy is gone once the import has read it)."""
        with open(self.path, "rb") as f:
            damage = check_file(f)
        with self._recovered() as copy:
            rest = self._start(copy, plan, [Segment(stopped.start_ns)])
            rest.join()
        return damage, rest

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

    def _plan(self, reader: EpisodeReader, report: EpisodeReport, source: str = "") -> dict[str, TopicReport]:
        """Add the file's topics to the report; returns the ones we draw more of, by topic."""
        wanted: dict[str, TopicReport] = {}
        for info in reader.topics():
            topic = TopicReport(info.topic, info.type_name, info.count, source=source)
            report.topics.append(topic)
            if not info.decodable:
                topic.skipped = f"{reader.undecodable.get(info.topic, 'not decodable')}; rerun's importer keeps it raw"
                continue
            if info.type_name in IMPORTED:
                topic.shown.append(IMPORTED[info.type_name])
            if info.type_name in HANDLERS and info.count:
                wanted[info.topic] = topic
            elif info.type_name == DESCRIPTION:
                topic.shown.append("description (text)")
            elif info.type_name in NOT_DRAWN:
                topic.skipped = NOT_DRAWN[info.type_name]
            elif not topic.shown:
                topic.skipped = f"no view for {info.type_name}; rerun's importer keeps the raw message"
        return wanted

    def _start(self, path: Path, plan: ImportPlan, segments: list[Segment] | None = None) -> Importer:
        importer = Importer(self.rec, path, self.base, plan, segments)
        importer.start()
        return importer

    def _finish(
        self,
        chunks: dict[str, list[Chunk]],
        plan: ImportPlan,
        wanted: dict[str, TopicReport],
        topics: list[TopicReport],
    ) -> None:
        """Our views of the wanted topics, from their imported ``chunks``; ``topics``: the file's, in the report."""
        self._wanted = wanted
        self.streams = {topic: Stream.from_chunks(topic, wanted[topic].type_name, topic_chunks)
                        for topic, topic_chunks in chunks.items()}  # fmt: skip
        for topic, stream in self.streams.items():  # all read first: a view of one topic may need another's
            shown = HANDLERS[stream.type_name](self, stream) if stream is not None else None
            if shown:
                wanted[topic].shown.append(shown)
            elif wanted[topic].type_name in NOT_DRAWN:
                wanted[topic].skipped = NOT_DRAWN[wanted[topic].type_name]
        for topic in topics:
            if topic.topic in plan.depth:
                topic.shown.append(f"metric depth (1 m = {plan.depth[topic.topic]:g}) and its point cloud")

    def _describe(self, metadata) -> None:
        lines = [f"# {metadata.episode_id}", ""]
        lines += [f"- **{k}**: {v}" for k, v in metadata.to_record().items() if v and k != "package_versions"]
        self.rec.log(self.entity("episode"), rr.TextDocument("\n".join(lines), media_type="text/markdown"), static=True)


def _joints(view: EpisodeLogger, stream: Stream) -> str:
    shown = series.joint_series(view.rec, view.plots(stream.topic), stream)
    if view.robot is not None:
        posed = view.robot.pose_joints(view.rec, view.entity(stream.topic, "tf"), stream)
        if posed:
            shown += f"; robot links posed by {len(posed)} joints"
    return shown


def _fixture_joints(view: EpisodeLogger, stream: Stream) -> str | None:
    """Drawers, doors and knobs posed by the simulator's joints, for the parts the robot's object states name."""
    objects = view.streams.get(stream.topic.rsplit("/", 1)[0] + "/object_states")
    if view.world is None or objects is None:
        return None
    parts = list(groups(pc.list_flatten(objects.message.field("objects")).field("name")))
    return scene.fixture_joints(view.rec, view.entity(stream.topic), stream, view.world, parts) or None


def _plan_graphs(view: EpisodeLogger, stream: Stream) -> str:
    """The plan sidecar's graphs, read from its file (clouds and tracks are arrays the importer's columns bury)."""
    return plan_graphs(view.rec, view.entity("plan"), view.path.parent / view._wanted[stream.topic].source)


def _plot(fn: Callable[[rr.RecordingStream, str, Stream], str]) -> Handler:
    return lambda view, stream: fn(view.rec, view.plots(stream.topic), stream)


HANDLERS: dict[str, Handler] = {
    "foxglove.JointStates": _joints,
    "foxglove.PoseInFrame": lambda view, stream: scene.tcp_path(view.rec, view.entity(stream.topic, "tcp"), stream),
    "roboreel.ObjectStates": lambda view, stream: scene.object_poses(
        view.rec, view.entity(stream.topic), stream, view.world, view.entity("world")
    ),
    "roboreel.SimState": _fixture_joints,
    "roboreel.Action": _plot(series.action_series),
    "roboreel.PolicyOutput": _plot(series.action_series),
    "roboreel.TaskStatus": _plot(series.task_series),
    "roboreel.TeleopCommand": _plot(series.teleop_series),
    "roboreel.EpisodeOutcome": _plot(series.outcome_log),
    "roboreel.SkillSegment": _plot(skill_segments),
    "roboreel.ObjectGraph": _plan_graphs,
}


def log_episodes(rec: rr.RecordingStream, paths: list[Path], progress: Callable[[Path], None] = lambda p: None):
    """Log every episode into ``rec``, one entity subtree each when there are several; returns their reports (a file
    that cannot be shown is a report with its ``error``)."""
    robots: dict[str, scene.RobotModel | None] = {}
    scene.link_world(rec)
    reports = []
    for path in paths:
        base = "" if len(paths) == 1 else f"/{path.name.removesuffix('.mcap')}"
        try:
            reports.append(EpisodeLogger(rec, path, base, robots).log())
        except RoboreelError as exc:  # named in the report; the other files are still shown
            reports.append(EpisodeReport(path, path.name, base, None, error=" ".join(str(exc).split())))
        progress(path)
    return reports
