"""The recorder node: every sample a robot and its operator publish, written into episodes as it arrived.

It subscribes without decoding (the bytes on the wire are the bytes in the file) and
writes each sample with both times: ``log_time`` when it arrived here, ``publish_time``
the message's own timestamp, and the publisher's sequence number, so a reader can see
any gap. An episode starts and ends on the caller's word (the recording session, driven
by the operator's buttons); per-topic drops (samples that did not fit the queue) and
gaps (sequence numbers that never arrived) are counted per episode and written into its
outcome record. With ``ring_seconds`` the last seconds are also kept in memory, so "save
what just happened" can write them out after the fact.
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from ..schemas import codec
from ..schemas.episode_meta import EpisodeMetadata
from ..schemas.messages import MESSAGE_TYPES
from ..schemas.transport import Received, Subscriber, TopicCounts
from .episode_writer import EpisodeWriter

Log = MESSAGE_TYPES["foxglove.Log"]
LOG_TOPIC = "recorder/log"
#: A topic quiet for longer than this (s) is noted in the episode as an interruption.
SILENCE_S = 1.0
#: Seconds of samples always kept, from which an episode takes what arrived between a reset and its start.
BACKLOG_S = 2.0


@dataclass
class EpisodeCounts:
    """What one episode received, per topic."""

    messages: dict[str, int] = field(default_factory=dict)
    dropped: dict[str, int] = field(default_factory=dict)
    gaps: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)  # interruptions: a publisher restarted, a topic fell silent

    @property
    def total(self) -> int:
        return sum(self.messages.values())


class RecorderNode:
    """Subscribes to ``key_exprs`` and writes what arrives into the current episode (and the ring buffer)."""

    def __init__(
        self,
        session: zenoh.Session,
        out_dir: str | Path,
        key_exprs: Iterable[str] = ("panda/**", "teleop/**"),
        *,
        ring_seconds: float = 0.0,
        queue_size: int = 65536,
    ) -> None:
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.ring_seconds = ring_seconds
        # The last seconds of samples, kept always: an episode starting at a robot's reset takes the samples
        # published since the reset from here (they arrive before the caller learns the reset is done), and
        # the ring buffer saves from here.
        self._recent: collections.deque[Received] = collections.deque()
        self._horizon_ns = int(max(ring_seconds, BACKLOG_S) * 1e9)
        self._since: tuple[str, int] | None = None  # (robot topic prefix, reset stamp) of the episode being recorded
        self._lock = threading.Lock()
        self._writer: EpisodeWriter | None = None
        self._counts = EpisodeCounts()
        self._baseline: dict[str, tuple[int, int]] = {}  # topic -> (dropped, gaps) when the episode started
        self._last: dict[str, tuple[bytes | None, int]] = {}  # topic -> (publisher, arrival) of its last sample
        self._subscribers = [
            Subscriber(session, key, self._on_sample, decode=False, queue_size=queue_size) for key in key_exprs
        ]
        self.write_errors: list[str] = []

    # --- samples ---------------------------------------------------------------------------
    def _on_sample(self, sample: Received) -> None:
        if sample.stamp_ns is None:  # a message without a time of its own is filed under its arrival
            sample.stamp_ns = sample.recv_ns
        with self._lock:
            self._recent.append(sample)
            horizon = sample.recv_ns - self._horizon_ns
            while self._recent[0].recv_ns < horizon:
                self._recent.popleft()
            note = self._interruption(sample)
            if self._writer is not None:
                if note:
                    self._note(self._writer, note, sample.recv_ns)
                self._write(self._writer, sample)
                self._count_message(sample)

    def _count_message(self, sample: Received) -> None:
        self._counts.messages[sample.topic] = self._counts.messages.get(sample.topic, 0) + 1

    def _belongs(self, sample: Received) -> bool:
        """Whether a backlog sample is part of the episode starting: the robot's, stamped from its reset on.
        (Live samples all are: ``start`` drains what was queued before it, and a robot that restarts mid-episode
        starts a clock of its own, which may read earlier.)"""
        prefix, since = self._since
        return sample.topic.startswith(prefix) and sample.stamp_ns >= since

    def _interruption(self, sample: Received) -> str:
        """What broke the topic's stream just before ``sample``, if anything (a restart, a silence)."""
        publisher = sample.publisher
        last = self._last.get(sample.topic)
        self._last[sample.topic] = (publisher, sample.recv_ns)
        if last is None:
            return ""
        silent = (sample.recv_ns - last[1]) / 1e9
        if publisher is not None and last[0] is not None and publisher != last[0]:
            return f"{sample.topic}: the publisher restarted (silent for {silent:.2f} s)"
        if silent > SILENCE_S:
            return f"{sample.topic}: silent for {silent:.2f} s"
        return ""

    def _note(self, writer: EpisodeWriter, text: str, stamp: int) -> None:
        self._counts.notes.append(text)
        log = Log(level=Log.WARNING, message=text, name="recorder")
        codec.set_ns(log.timestamp, stamp)
        writer.write(LOG_TOPIC, log, log_time=stamp)

    def _write(self, writer: EpisodeWriter, sample: Received) -> None:
        try:
            writer.write_serialized(
                sample.topic,
                sample.type_name,
                sample.payload,
                log_time=sample.recv_ns,
                publish_time=sample.stamp_ns,
                sequence=sample.seq,
            )
        except Exception as exc:  # a full disk or a wrong type: keep the node alive, report it
            if len(self.write_errors) < 20:
                self.write_errors.append(f"{sample.topic}: {exc}")

    def topic_counts(self) -> dict[str, TopicCounts]:
        """Live counts of every subscribed topic since the node started."""
        out: dict[str, TopicCounts] = {}
        for sub in self._subscribers:
            out.update(sub.counts)
        return out

    # --- episodes --------------------------------------------------------------------------
    @property
    def recording(self) -> bool:
        return self._writer is not None

    def start(
        self,
        metadata: EpisodeMetadata,
        attachments: dict[str, tuple[bytes, str]] | None = None,
        *,
        since: tuple[str, int] | None = None,
    ) -> Path:
        """Open a new episode; ``attachments`` maps a name to (bytes, media type).

        ``since`` = (robot topic prefix, stamp of the robot's reset): the episode begins with
        that robot's samples stamped from the reset on, including those that arrived before
        this call, and none of the older ones; other topics begin now.
        """
        writer = EpisodeWriter(self.out_dir, metadata)
        for name, (data, media_type) in (attachments or {}).items():
            writer.attach(name, data, media_type)
        self.drain()  # what is still queued belongs to before this call
        with self._lock:
            if self._writer is not None:
                writer.discard()
                raise RuntimeError("an episode is already being recorded; finish or discard it first")
            self._counts = EpisodeCounts()
            self._since = (since[0].rstrip("/") + "/", since[1]) if since else None
            if self._since is not None:
                for sample in self._recent:
                    if self._belongs(sample):
                        self._write(writer, sample)
                        self._count_message(sample)
            self._writer = writer
            self._baseline = {t: (c.dropped, c.gaps) for t, c in self.topic_counts().items()}
        return writer.part_path

    def _detach(self, settle: float) -> tuple[EpisodeWriter, EpisodeCounts]:
        self.drain(settle)
        with self._lock:
            writer, counts = self._writer, self._counts
            if writer is None:
                raise RuntimeError("no episode is being recorded")
            self._writer = None
        for topic, now in self.topic_counts().items():
            dropped0, gaps0 = self._baseline.get(topic, (0, 0))
            if now.dropped - dropped0:
                counts.dropped[topic] = now.dropped - dropped0
            if now.gaps - gaps0:
                counts.gaps[topic] = now.gaps - gaps0
        return writer, counts

    def finish(self, outcome: str, reason: str = "", settle: float = 0.2) -> tuple[Path, EpisodeCounts]:
        """Close the episode as ``outcome``, after waiting ``settle`` s for samples still in flight."""
        writer, counts = self._detach(settle)
        path = writer.close(outcome, reason=reason, dropped=counts.dropped, gaps=counts.gaps)
        return path, counts

    def discard(self) -> EpisodeCounts:
        """Delete the episode being recorded (the operator said so)."""
        writer, counts = self._detach(0.0)
        writer.discard()
        return counts

    def save_ring(self, metadata: EpisodeMetadata) -> Path:
        """Write the last ``ring_seconds`` of samples into an episode of their own."""
        if self.ring_seconds <= 0:
            raise RuntimeError("the ring buffer is off; start the recorder with ring_seconds > 0")
        with self._lock:
            last = self._recent[-1].recv_ns if self._recent else 0
            samples = [s for s in self._recent if s.recv_ns >= last - int(self.ring_seconds * 1e9)]
        writer = EpisodeWriter(self.out_dir, metadata)
        for sample in samples:
            self._write(writer, sample)
        return writer.close("unknown", reason=f"ring buffer: the last {self.ring_seconds:g} s")

    def drain(self, timeout: float = 1.0) -> None:
        """Wait (up to ``timeout``) until every sample received so far has been handled."""
        deadline = time.monotonic() + timeout
        for sub in self._subscribers:
            sub.drain(max(0.0, deadline - time.monotonic()))

    def close(self) -> None:
        for sub in self._subscribers:
            sub.close()
        with self._lock:
            writer, self._writer = self._writer, None
        if writer is not None:  # still recording: keep what there is, labelled as cut short
            writer.close("unknown", reason="the recorder stopped during the episode")
