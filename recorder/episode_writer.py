"""Crash-safe writing of one episode to one MCAP file (ARCHITECTURE.md section 4).

Why it is built this way:

* The file is written as ``<id>.mcap.part`` and renamed only when closed, so a reader
  never mistakes a half-written episode for a finished one, and ``reel log recover``
  knows which files need it.
* Messages are buffered per *lane* (state / bulk arrays / already compressed) and each lane is
  written as its own MCAP chunk when it reaches ``chunk_size`` bytes or has held data for
  ``chunk_seconds``. A background thread enforces the time bound even when no new message
  arrives, so a killed recorder loses at most about ``chunk_seconds`` of data.
* State topics are zstd-compressed; JPEG frames and video are stored as they are, since
  compressing them again only costs CPU.
* Every OS error (disk full, read-only directory) becomes an EpisodeWriteError that
  names the file and what to do; earlier episodes in the directory are never opened.
"""

from __future__ import annotations

import errno
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import NoReturn

from google.protobuf.message import Message
from mcap.well_known import MessageEncoding
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from roboreel.schemas.codec import message_time_ns, set_ns
from roboreel.schemas.episode_meta import INFO_TOPIC, METADATA_NAME, OUTCOME_TOPIC, EpisodeMetadata
from roboreel.schemas.errors import RoboreelError
from roboreel.schemas.mcap_io import (
    LIBRARY,
    MESSAGE_OVERHEAD,
    PendingMessage,
    add_messages,
    register_protobuf_schema,
    set_chunk_compression,
)
from roboreel.schemas.messages import MESSAGE_TYPES, EpisodeOutcome, lane_of
from roboreel.schemas.registry import REGISTRY, TopicRegistry

PART_SUFFIX = ".part"
DEFAULT_CHUNK_SIZE = 1 << 20
DEFAULT_CHUNK_SECONDS = 1.0

_HINTS = {
    errno.ENOSPC: "the disk is full: free space or write to another --out directory",
    errno.EDQUOT: "the disk quota is exhausted: free space or write to another --out directory",
    errno.EROFS: "the file system is read-only: choose a writable --out directory",
    errno.EACCES: "permission denied: choose a directory you can write to",
    errno.EPERM: "permission denied: choose a directory you can write to",
    errno.EFBIG: "the file exceeds the file-size limit of this process or file system",
}


class EpisodeWriteError(RoboreelError, OSError):
    """Writing an episode failed; the message names the file and the fix."""


class EpisodeExistsError(EpisodeWriteError, FileExistsError):
    """The episode (or the ``.part`` of an interrupted one) is already there; episodes are never overwritten."""


def _write_error(path: Path, exc: OSError, doing: str) -> EpisodeWriteError:
    hint = _HINTS.get(exc.errno or 0, "check the directory and the disk")
    kept = f"; the messages already flushed stay in {path} (reel log recover {path})" if path.exists() else ""
    err = EpisodeWriteError(exc.errno, f"cannot {doing} {path}: {exc.strerror or exc} ({hint}){kept}")
    err.filename = str(path)
    return err


@dataclass
class _Lane:
    """Messages waiting to become one chunk of a given compression."""

    compression: CompressionType
    pending: list[PendingMessage] = field(default_factory=list)
    nbytes: int = 0
    opened_at: float = 0.0  # monotonic time of the oldest pending message


@dataclass
class _Channel:
    id: int
    type_name: str
    lane: _Lane
    sequence: int = 0
    count: int = 0


class EpisodeWriter:
    """Writes one episode; use as a context manager or call :meth:`close`.

    ``write`` takes protobuf messages; ``write_serialized`` takes bytes already encoded
    (what a Zenoh subscriber receives), so recording never decodes and re-encodes.
    """

    def __init__(
        self,
        directory: str | os.PathLike,
        metadata: EpisodeMetadata,
        *,
        registry: TopicRegistry = REGISTRY,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        chunk_seconds: float = DEFAULT_CHUNK_SECONDS,
        fsync: bool = False,
    ) -> None:
        self.metadata = metadata
        self.directory = Path(directory)
        self.path = self.directory / f"{metadata.episode_id}.mcap"
        self.part_path = self.path.with_name(self.path.name + PART_SUFFIX)
        self._registry = registry
        self._chunk_size = chunk_size
        self._chunk_seconds = chunk_seconds
        self._fsync = fsync
        self._lock = threading.Lock()
        self._channels: dict[str, _Channel] = {}
        self._schemas: dict[str, int] = {}
        # Small state messages, bulk raw arrays and precompressed frames never share a chunk, so
        # reading a state topic never decompresses images and images are never compressed twice.
        self._lanes = {
            "state": _Lane(CompressionType.ZSTD),
            "bulk": _Lane(CompressionType.ZSTD),
            "precompressed": _Lane(CompressionType.NONE),
        }
        self._failure: EpisodeWriteError | None = None
        self._closed = False
        self._open_file()
        self._stop = threading.Event()
        self._flusher = threading.Thread(target=self._flush_aged_loop, name=f"flush-{metadata.episode_id}", daemon=True)
        self._flusher.start()
        self.write(INFO_TOPIC, metadata.to_info(), log_time=metadata.created_ns)

    # --- opening ---------------------------------------------------------------------------
    def _open_file(self) -> None:
        if self.path.exists():
            raise EpisodeExistsError(
                f"episode {self.path} already exists; episodes are never overwritten: choose another --out or id"
            )
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            # "x": a leftover .part from a crash is evidence, never clobbered.
            self._file = open(self.part_path, "xb")  # noqa: SIM115 - lives as long as the writer
        except FileExistsError:
            raise EpisodeExistsError(
                f"{self.part_path} is left from an interrupted recording; "
                f"recover it with `reel log recover {self.part_path}` or choose another episode id"
            ) from None
        except OSError as exc:
            raise _write_error(self.part_path, exc, "create") from exc
        try:
            # chunk_size is ours to enforce per lane; the inner writer must never cut on its own. The data section's
            # CRC lets a reader check the whole file in one pass of zlib instead of decompressing every chunk.
            self._mcap = McapWriter(
                self._file, chunk_size=1 << 62, compression=CompressionType.ZSTD, enable_data_crcs=True
            )
            self._mcap.start(profile="", library=LIBRARY)
            self._file.flush()
        except OSError as exc:
            self._fail(exc, "write")

    # --- writing ---------------------------------------------------------------------------
    def write(
        self,
        topic: str,
        message: Message,
        *,
        log_time: int | None = None,
        publish_time: int | None = None,
    ) -> None:
        """Append ``message`` on ``topic``; ``publish_time`` defaults to its own timestamp."""
        if publish_time is None:
            publish_time = message_time_ns(message) or None  # an unset timestamp reads as 0
        self.write_serialized(
            topic,
            message.DESCRIPTOR.full_name,
            message.SerializeToString(),
            log_time=log_time,
            publish_time=publish_time,
        )

    def write_serialized(
        self,
        topic: str,
        type_name: str,
        data: bytes,
        *,
        log_time: int | None = None,
        publish_time: int | None = None,
        sequence: int | None = None,
    ) -> None:
        """Append an encoded message of type ``type_name``; times default to now. ``sequence`` keeps the
        publisher's own sequence number (a recorder's gaps then show in the file); by default messages are
        numbered per channel."""
        if log_time is None:
            log_time = time.time_ns()
        if publish_time is None:
            publish_time = log_time
        size = len(data) + MESSAGE_OVERHEAD
        with self._lock:
            self._raise_if_unusable()
            channel = self._channels.get(topic) or self._add_channel(topic, type_name)
            if channel.type_name != type_name:
                self._registry.check(topic, type_name)  # raises, naming both types
            lane = channel.lane
            if lane.pending and lane.nbytes + size > self._chunk_size:
                self._flush_lane(lane)  # cut before, not after, the message that would overflow
            if not lane.pending:
                lane.opened_at = time.monotonic()
            number = channel.sequence if sequence is None else sequence
            lane.pending.append((channel.id, log_time, publish_time, data, number))
            channel.sequence += 1
            channel.count += 1
            lane.nbytes += size

    def _add_channel(self, topic: str, type_name: str) -> _Channel:
        self._registry.check(topic, type_name)
        try:
            schema_id = self._schemas.get(type_name)
            if schema_id is None:
                schema_id = self._schemas[type_name] = register_protobuf_schema(self._mcap, MESSAGE_TYPES[type_name])
            channel_id = self._mcap.register_channel(topic, MessageEncoding.Protobuf, schema_id)
        except OSError as exc:
            self._fail(exc, "write")
        lane = self._lanes[lane_of(type_name)]
        channel = self._channels[topic] = _Channel(channel_id, type_name, lane)
        return channel

    def attach(self, name: str, data: bytes, media_type: str = "application/octet-stream") -> None:
        """Store a file (model XML, task spec) inside the episode."""
        now = time.time_ns()
        with self._lock:
            self._raise_if_unusable()
            try:
                self._mcap.add_attachment(create_time=now, log_time=now, name=name, media_type=media_type, data=data)
                self._file.flush()
            except OSError as exc:
                self._fail(exc, "write")

    # --- chunking --------------------------------------------------------------------------
    def _flush_lane(self, lane: _Lane) -> None:
        """Write the lane's pending messages as one chunk and push it to the OS."""
        if not lane.pending:
            return
        try:
            add_messages(self._mcap, lane.pending)
            lane.pending.clear()
            lane.nbytes = 0
            set_chunk_compression(self._mcap, lane.compression)
            self._mcap.flush()  # finalises the chunk and flushes the Python buffer to the OS
            if self._fsync:
                os.fsync(self._file.fileno())
        except OSError as exc:
            self._fail(exc, "write")

    def _flush_aged_loop(self) -> None:
        # Flush a little before the bound, so scheduling jitter still keeps data at risk <= chunk_seconds.
        period = max(self._chunk_seconds / 20, 0.005)
        threshold = self._chunk_seconds * 0.8
        while not self._stop.wait(period):
            with self._lock:
                if self._closed or self._failure:
                    return
                deadline = time.monotonic() - threshold
                for lane in self._lanes.values():
                    if lane.pending and lane.opened_at <= deadline:
                        try:
                            self._flush_lane(lane)
                        except EpisodeWriteError:
                            return

    def flush(self) -> None:
        """Write every pending message now (a chunk per lane)."""
        with self._lock:
            self._raise_if_unusable()
            for lane in self._lanes.values():
                self._flush_lane(lane)

    # --- closing ---------------------------------------------------------------------------
    def close(
        self,
        outcome: str = "unknown",
        *,
        reason: str = "",
        dropped: dict[str, int] | None = None,
        gaps: dict[str, int] | None = None,
    ) -> Path:
        """Finish the file with its outcome and rename it to ``<id>.mcap``; returns that path."""
        self.metadata = self.metadata.with_outcome(outcome)
        end = EpisodeOutcome(outcome=outcome, reason=reason)
        set_ns(end.timestamp, time.time_ns())
        end.dropped.update(dropped or {})
        end.gaps.update(gaps or {})
        self.write(OUTCOME_TOPIC, end)
        self._stop.set()
        self._flusher.join()
        with self._lock:
            self._raise_if_unusable()
            for lane in self._lanes.values():
                self._flush_lane(lane)
            try:
                self._mcap.add_metadata(METADATA_NAME, self.metadata.to_record())
                self._mcap.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
                self._file.close()
            except OSError as exc:
                self._fail(exc, "finish")
            self._closed = True
            if self.path.exists():
                raise EpisodeExistsError(f"{self.path} appeared while recording; the episode stays at {self.part_path}")
            os.rename(self.part_path, self.path)
        return self.path

    def discard(self) -> None:
        """Drop the episode entirely (the operator discarded it)."""
        self._stop.set()
        self._flusher.join()
        with self._lock:
            self._closed = True
            self._file.close()
            self.part_path.unlink(missing_ok=True)

    @property
    def message_counts(self) -> dict[str, int]:
        return {topic: ch.count for topic, ch in self._channels.items()}

    def _raise_if_unusable(self) -> None:
        if self._failure is not None:
            raise self._failure
        if self._closed:
            raise ValueError(f"episode {self.path} is already closed")

    def _fail(self, exc: OSError, doing: str) -> NoReturn:
        self._failure = _write_error(self.part_path, exc, doing)
        raise self._failure from exc

    def __enter__(self) -> EpisodeWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._closed:
            return
        if exc is None:
            self.close(self.metadata.outcome)
        elif self._failure is None:
            # Keep what was recorded: an exception in the caller is not a reason to lose data.
            self.close("unknown", reason=f"{type(exc).__name__}: {exc}")
        else:
            self._stop.set()
