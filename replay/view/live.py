"""The viewer as a node: a robot's topics, as they happen, in rerun, with the entities and layout of a file view.

The viewer is a node like the others (ARCHITECTURE.md section 6): it subscribes to
``<robot>/**`` and ``teleop/**`` over Zenoh, undecoded, into bounded queues. Every ``period``
(0.2 s) the samples received meanwhile are written, as they came, into a small MCAP file with
the registry's schemas and sent through the very pipeline of a file view (rerun's MCAP importer,
then ``viewer.py``'s handlers for the joints, objects and series), so a live view and the view
of the episode recorded from it have the same entities by construction. The robot's model is
logged once, with the first batch; the first batch that poses objects also carries what a
recording attaches from the robot's ``info`` service (the task and the MuJoCo model), so the
objects' geometry is drawn once, as static geometry, as in a file view.

It never slows the robot: the subscribers' callbacks only append to a list, and a batch whose
samples arrived more than ``max_lag`` seconds ago (rerun fell behind) is dropped and counted,
so what is shown stays within a second of when it arrived. The summary counts the samples
shown, those dropped here and those the subscribers' queues dropped.
"""

from __future__ import annotations

import functools
import json
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path

import rerun as rr
import zenoh
from mcap.well_known import MessageEncoding
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_protobuf.schema import build_file_descriptor_set

from roboreel.schemas.episode_meta import METADATA_NAME, EpisodeMetadata
from roboreel.schemas.mcap_io import LIBRARY
from roboreel.schemas.messages import MESSAGE_TYPES
from roboreel.schemas.transport import Received, Subscriber, TransportError, call

from . import scene
from .blueprint import Workspace, cameras, default_blueprint
from .viewer import EpisodeLogger, EpisodeReport, TopicReport

PERIOD_S = 0.2
MAX_LAG_S = 0.7  # plus the time a batch takes to import: what is shown is within a second
QUEUE_SIZE = 4096
INFO_TIMEOUT_S = 2.0  # how long the robot's info service is waited for, once


@dataclass
class LiveSummary:
    """What a live view showed and what it let go."""

    batches: int = 0
    shown: int = 0  # samples sent to rerun
    dropped: int = 0  # samples dropped here: they waited longer than max_lag while rerun was behind
    dropped_batches: int = 0
    queue_dropped: int = 0  # samples the subscribers' queues discarded (this node's threads fell behind)
    by_topic: Counter = field(default_factory=Counter)  # samples shown, per topic

    def describe(self) -> str:
        return (
            f"live view: {self.shown:,} messages on {len(self.by_topic)} topics in {self.batches} batches; "
            f"dropped {self.dropped:,} in {self.dropped_batches} batches (rerun behind) "
            f"and {self.queue_dropped:,} in the subscribers' queues"
        )


@functools.cache
def _schema(type_name: str) -> bytes:
    return build_file_descriptor_set(MESSAGE_TYPES[type_name]).SerializeToString()


def write_batch(
    path: Path, samples: list[Received], metadata: EpisodeMetadata, attachments: dict[str, tuple[bytes, str]]
) -> None:
    """The samples as an MCAP file, as a recorder would write them (log time the arrival, publish time the stamp),
    with the episode's metadata and ``attachments`` (name -> data, media type)."""
    with open(path, "wb") as f:
        writer = McapWriter(f, compression=CompressionType.NONE)
        writer.start(profile="", library=LIBRARY)
        writer.add_metadata(METADATA_NAME, metadata.to_record())
        now = time.time_ns()
        for name, (data, media_type) in attachments.items():
            writer.add_attachment(create_time=now, log_time=now, name=name, media_type=media_type, data=data)
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for sample in samples:
            channel = channels.get(sample.topic)
            if channel is None:
                schema = schemas.get(sample.type_name)
                if schema is None:
                    schema = schemas[sample.type_name] = writer.register_schema(
                        sample.type_name, "protobuf", _schema(sample.type_name)
                    )
                channel = channels[sample.topic] = writer.register_channel(
                    sample.topic, MessageEncoding.Protobuf, schema
                )
            stamp = sample.stamp_ns if sample.stamp_ns is not None else sample.recv_ns
            writer.add_message(channel, sample.recv_ns, sample.payload, stamp, sample.seq or 0)
        writer.finish()


class LiveView:
    """Streams ``robot``'s topics from ``session`` into ``rec`` until ``run``'s stop event is set."""

    def __init__(
        self,
        session: zenoh.Session,
        rec: rr.RecordingStream,
        robot: str = "panda",
        *,
        period: float = PERIOD_S,
        max_lag: float = MAX_LAG_S,
        queue_size: int = QUEUE_SIZE,
    ) -> None:
        self.rec, self.robot, self.period, self.max_lag_ns = rec, robot, period, int(max_lag * 1e9)
        self.summary = LiveSummary()
        self._session = session
        self._metadata = EpisodeMetadata(episode_id=f"live-{robot}", robot=robot, source="teleop")
        self._attachments: dict[str, tuple[bytes, str]] = {}  # the task and model, until a batch has carried them
        self._pending: list[Received] = []
        self._lock = threading.Lock()
        self._robots: dict[str, scene.RobotModel | None] = {}  # the robot model, logged with the first batch
        self._topics: dict[str, TopicReport] = {}
        self._poses: dict[str, list] = {"foxglove.FrameTransforms": [], "roboreel.ObjectStates": []}
        self._layout: tuple | None = None  # what the blueprint sent was built from
        self._subscribers = [
            Subscriber(session, key, self._on_sample, queue_size=queue_size, decode=False)
            for key in (f"{robot}/**", "teleop/**")
        ]

    def _describe_robot(self) -> None:
        """The robot's task and model from its ``info`` service, as a recording attaches them (``task.yaml``,
        ``model.xml``), so the first batch is drawn as an episode is; a robot without that service (a real robot's
        driver) is shown without them."""
        try:
            info = json.loads(call(self._session, f"{self.robot}/service/info", b"{}", timeout=INFO_TIMEOUT_S))
        except TransportError:
            return
        task, language = info.get("task", ""), info.get("language", "")
        self._metadata = replace(self._metadata, task_id=task, language_instruction=language)
        for name, key, media_type in (
            ("task.yaml", "task_yaml", "application/yaml"),
            ("model.xml", "model_xml", "application/xml"),
        ):
            if info.get(key):
                self._attachments[name] = (info[key].encode(), media_type)

    def _on_sample(self, sample: Received) -> None:
        """On a subscriber's thread: keep it for the next batch, nothing more (the robot never waits on rerun)."""
        with self._lock:
            self._pending.append(sample)

    def run(self, stop: threading.Event) -> LiveSummary:
        """Send a batch every ``period`` until ``stop`` is set, then the last one; returns the summary."""
        scene.link_world(self.rec)
        self._describe_robot()
        with tempfile.TemporaryDirectory(prefix="reel-live-") as tmp:
            batch = Path(tmp) / "batch.mcap"
            try:
                while not stop.wait(self.period):
                    self._send(batch)
            finally:
                for sub in self._subscribers:
                    sub.close()
                self._send(batch)
        self.summary.queue_dropped = sum(c.dropped for sub in self._subscribers for c in sub.counts.values())
        return self.summary

    def _send(self, path: Path) -> None:
        with self._lock:
            samples, self._pending = self._pending, []
        if not samples:
            return
        if time.time_ns() - samples[0].recv_ns > self.max_lag_ns:  # rerun fell behind: let this batch go
            self.summary.dropped += len(samples)
            self.summary.dropped_batches += 1
            return
        # The model goes with the first batch that poses objects, where the view draws their geometry (once: it is
        # static); a batch without object states would only compile it for nothing.
        posed = any(s.type_name == "roboreel.ObjectStates" for s in samples)
        write_batch(path, samples, self._metadata, self._attachments if posed else {})
        if posed:
            self._attachments = {}
        report = EpisodeLogger(self.rec, path, "", self._robots).log()
        self.summary.batches += 1
        self.summary.shown += len(samples)
        self.summary.by_topic.update(s.topic for s in samples)
        self._lay_out(report, samples)

    def _lay_out(self, batch: EpisodeReport, samples: list[Received]) -> None:
        """Send the default layout once the topics (and where things are) are known, and again when they change."""
        for t in batch.topics:
            self._topics.setdefault(t.topic, t)
        for sample in samples:
            if sample.type_name in self._poses and len(self._poses[sample.type_name]) < 1:
                self._poses[sample.type_name].append(MESSAGE_TYPES[sample.type_name].FromString(sample.payload))
        seen = (tuple(sorted(self._topics)), tuple(len(v) for v in self._poses.values()))
        if seen == self._layout:
            return
        self._layout = seen
        report = EpisodeReport(batch.path, batch.name, "", self.robot, topics=list(self._topics.values()))
        workspace = Workspace.from_messages(*self._poses.values(), cameras=cameras(report.topics))
        self.rec.send_blueprint(default_blueprint([report], workspace))
