"""Reading episodes, and any other MCAP file, by topic and time.

The reader opens roboreel episodes and foreign MCAP files alike: what it can decode it
returns as typed protobuf messages, what it cannot (other encodings, broken schemas) it
lists in ``undecodable`` instead of failing. A file without a summary (a ``.part`` left by
a killed recorder, or an unindexed file) is read linearly up to where it is damaged.

``latest_at`` answers from the MCAP chunk and message indexes: it reads one message
index and decompresses one chunk, whatever the file's size. Chunk CRCs are not checked on
these reads (that would cost reading a camera stream at half the bare library's speed):
``replay.index`` and ``replay.check`` check every chunk of a file once; a damaged chunk met
here (it does not decompress, or its records or messages do not parse) is an error naming
the file and the commands that say more.
"""

from __future__ import annotations

import bisect
import io
import struct
from collections import OrderedDict, defaultdict
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zstandard
from google.protobuf.message import DecodeError
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, ChunkIndex, Message, Metadata, Schema
from mcap.stream_reader import get_chunk_data_stream
from mcap.summary import Summary
from mcap_protobuf.decoder import DecoderFactory

from roboreel.schemas.episode_meta import INFO_TOPIC, METADATA_NAME, OUTCOME_TOPIC, EpisodeMetadata
from roboreel.schemas.errors import RoboreelError
from roboreel.schemas.messages import MESSAGE_TYPES

from .records import EpisodeMessage, RawMessage
from .salvage import SalvageEnd, iter_salvaged


class EpisodeReadError(RoboreelError, OSError):
    """The file cannot be read as an episode; the message says why and what to do."""


def cannot_open(path: Path, exc: OSError) -> str:
    """Why ``path`` cannot be opened, and what to do: a permission problem is not a damaged file."""
    if isinstance(exc, PermissionError):
        return f"permission denied: you may not read {path}; `chmod a+r {path}` (or ask its owner) to read it"
    if isinstance(exc, FileNotFoundError):
        return f"cannot open {path}: it does not exist"
    return f"cannot open {path}: {exc.strerror or exc}"


def corrupt(path: Path, exc: Exception) -> str:
    """The message for data that fails its check while being read."""
    return (
        f"{path} is corrupt ({type(exc).__name__}: {exc}); `reel log check {path}` names the damaged chunks, "
        f"`reel log recover {path} -o FIXED.mcap` keeps the intact ones"
    )


class MissingTopicError(RoboreelError, KeyError):
    """An episode without a topic that was asked for; the message names the file and the topics it has."""

    def __str__(self) -> str:  # KeyError quotes its argument; this is a sentence
        return str(self.args[0])


@dataclass(frozen=True)
class TopicInfo:
    topic: str
    type_name: str
    message_encoding: str
    count: int
    start_ns: int
    end_ns: int
    decodable: bool

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9

    @property
    def rate_hz(self) -> float:
        return (self.count - 1) / self.duration_s if self.count > 1 and self.end_ns > self.start_ns else 0.0


@dataclass
class _LinearContent:
    """Everything a linear pass over an unindexed file learns."""

    summary: Summary = field(default_factory=Summary)
    messages: list[Message] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Any] = field(default_factory=list)
    end: SalvageEnd = field(default_factory=lambda: SalvageEnd(0, 0, False))


Decoder = Callable[[bytes], Any]
#: What reading a damaged chunk raises: a failed decompression, records that do not parse.
_DAMAGE = (McapError, ValueError, EOFError, RuntimeError, struct.error, zstandard.ZstdError)


class EpisodeReader:
    """Open with ``EpisodeReader(path)`` or as a context manager."""

    def __init__(self, path: str | Path, *, chunk_cache: int = 4) -> None:
        self.path = Path(path)
        try:
            self._file = open(self.path, "rb")  # noqa: SIM115 - lives as long as the reader
        except OSError as exc:
            raise EpisodeReadError(exc.errno, cannot_open(self.path, exc)) from exc
        self._linear: _LinearContent | None = None
        try:
            self._seeking = SeekingReader(self._file)
            self.summary = self._seeking.get_summary() or self._scan_linearly()
        except McapError as exc:
            if "magic" in str(exc).lower() or "Magic" in type(exc).__name__:
                self.close()
                raise EpisodeReadError(f"{self.path} is not an MCAP file (bad magic bytes)") from exc
            self.summary = self._scan_linearly()
        except Exception:
            self.summary = self._scan_linearly()
        self._decoders: dict[int, Decoder | None] = {}
        self.undecodable: dict[str, str] = {}  # topic -> why
        self._foreign_factory = DecoderFactory()
        for channel in self.summary.channels.values():
            self._decoders[channel.id] = self._make_decoder(channel)
        self._chunk_cache: OrderedDict[int, bytes] = OrderedDict()
        self._chunk_cache_size = chunk_cache
        self._by_channel = self._chunks_by_channel()
        self._channel_of_topic = {c.topic: c for c in self.summary.channels.values()}

    # --- opening ---------------------------------------------------------------------------
    def _scan_linearly(self) -> Summary:
        content = _LinearContent()
        for record, _chunk in iter_salvaged(self._file, content.end):
            if isinstance(record, Schema):
                content.summary.schemas[record.id] = record
            elif isinstance(record, Channel):
                content.summary.channels[record.id] = record
            elif isinstance(record, Message):
                content.messages.append(record)
            elif isinstance(record, Metadata):
                content.metadata.append(record)
            elif type(record).__name__ == "Attachment":
                content.attachments.append(record)
        if content.end.error and content.end.good_bytes <= 8:
            self.close()
            raise EpisodeReadError(f"{self.path}: {content.end.error}")
        content.messages.sort(key=lambda m: m.log_time)
        self._linear = content
        return content.summary

    @property
    def indexed(self) -> bool:
        """False for a file read linearly because it has no summary (e.g. a ``.part``)."""
        return self._linear is None

    @property
    def damage(self) -> SalvageEnd | None:
        """For an unindexed file: where readable data ends (``complete`` if nothing is cut)."""
        return self._linear.end if self._linear else None

    def _make_decoder(self, channel: Channel) -> Decoder | None:
        schema = self.summary.schemas.get(channel.schema_id)
        if channel.message_encoding != "protobuf" or schema is None or schema.encoding != "protobuf":
            encoding = schema.encoding if schema else "none"
            self.undecodable[channel.topic] = (
                f"message encoding {channel.message_encoding!r}, schema encoding {encoding!r}"
            )
            return None
        known = MESSAGE_TYPES.get(schema.name)
        if known is not None:
            return known.FromString
        try:
            return self._foreign_factory.decoder_for(channel.message_encoding, schema)
        except Exception as exc:
            self.undecodable[channel.topic] = f"schema {schema.name!r} cannot be loaded: {exc}"
            return None

    def _chunks_by_channel(self) -> dict[int, tuple[list[int], list[ChunkIndex]]]:
        """Per channel, the chunks that hold it, sorted by start time (for bisecting)."""
        groups: dict[int, list[ChunkIndex]] = defaultdict(list)
        for chunk_index in self.summary.chunk_indexes:
            for channel_id in chunk_index.message_index_offsets:
                groups[channel_id].append(chunk_index)
        out = {}
        for channel_id, chunks in groups.items():
            chunks.sort(key=lambda c: c.message_start_time)
            out[channel_id] = ([c.message_start_time for c in chunks], chunks)
        return out

    # --- what is inside --------------------------------------------------------------------
    def type_name(self, topic: str) -> str:
        channel = self._channel(topic)
        schema = self.summary.schemas.get(channel.schema_id)
        return schema.name if schema else ""

    def _channel(self, topic: str) -> Channel:
        try:
            return self._channel_of_topic[topic]
        except KeyError:
            raise MissingTopicError(
                f"{self.path} has no topic {topic!r}; it has: {', '.join(sorted(self._channel_of_topic))}"
            ) from None

    def topics(self) -> list[TopicInfo]:
        """Every topic with its type, message count and time span, sorted by name."""
        counts, spans = self._counts_and_spans()
        infos = []
        for channel in self.summary.channels.values():
            start, end = spans.get(channel.id, (0, 0))
            infos.append(
                TopicInfo(
                    topic=channel.topic,
                    type_name=self.type_name(channel.topic),
                    message_encoding=channel.message_encoding,
                    count=counts.get(channel.id, 0),
                    start_ns=start,
                    end_ns=end,
                    decodable=self._decoders.get(channel.id) is not None,
                )
            )
        return sorted(infos, key=lambda t: t.topic)

    def _counts_and_spans(self) -> tuple[dict[int, int], dict[int, tuple[int, int]]]:
        if self._linear is not None:
            counts: dict[int, int] = defaultdict(int)
            spans: dict[int, tuple[int, int]] = {}
            for m in self._linear.messages:
                counts[m.channel_id] += 1
                lo, hi = spans.get(m.channel_id, (m.log_time, m.log_time))
                spans[m.channel_id] = (min(lo, m.log_time), max(hi, m.log_time))
            return counts, spans
        stats = self.summary.statistics
        counts = dict(stats.channel_message_counts) if stats else {}
        spans = {}
        for channel_id, (_starts, chunks) in self._by_channel.items():
            spans[channel_id] = (self._first_time(channel_id, chunks), self._last_time(channel_id, chunks))
        return counts, spans

    def _first_time(self, channel_id: int, chunks_by_start: list[ChunkIndex]) -> int:
        first = None
        for chunk in chunks_by_start:  # chunks may overlap: stop once none can start earlier
            if first is not None and chunk.message_start_time >= first:
                break
            t = self._message_index(chunk, channel_id)[0][0]
            first = t if first is None else min(first, t)
        return first or 0

    def _last_time(self, channel_id: int, chunks_by_start: list[ChunkIndex]) -> int:
        last = None
        for chunk in sorted(chunks_by_start, key=lambda c: c.message_end_time, reverse=True):
            if last is not None and chunk.message_end_time <= last:
                break
            t = self._message_index(chunk, channel_id)[-1][0]
            last = t if last is None else max(last, t)
        return last or 0

    @property
    def message_count(self) -> int:
        if self._linear is not None:
            return len(self._linear.messages)
        stats = self.summary.statistics
        return stats.message_count if stats else 0

    @property
    def time_span(self) -> tuple[int, int]:
        """(first, last) log time over all messages, in ns."""
        if self._linear is not None:
            msgs = self._linear.messages
            return (msgs[0].log_time, msgs[-1].log_time) if msgs else (0, 0)
        stats = self.summary.statistics
        return (stats.message_start_time, stats.message_end_time) if stats else (0, 0)

    def metadata_records(self) -> dict[str, dict[str, str]]:
        """All MCAP metadata records by name (the last one wins for repeated names)."""
        if self._linear is not None:
            return {m.name: dict(m.metadata) for m in self._linear.metadata}
        return {m.name: dict(m.metadata) for m in self._seeking.iter_metadata()}

    @property
    def metadata(self) -> EpisodeMetadata | None:
        """The episode's metadata; for an unfinished episode, rebuilt from ``episode/info``."""
        record = self.metadata_records().get(METADATA_NAME)
        if record is not None:
            return EpisodeMetadata.from_record(record)
        if INFO_TOPIC not in self._channel_of_topic:
            return None
        info = next(self.messages([INFO_TOPIC]), None)
        if info is None:
            return None
        outcome = next(self.messages([OUTCOME_TOPIC]), None) if OUTCOME_TOPIC in self._channel_of_topic else None
        return EpisodeMetadata.from_info(info.message, outcome.message.outcome if outcome else "unknown")

    @property
    def is_episode(self) -> bool:
        """Whether this file was written as a roboreel episode (vs. a foreign MCAP)."""
        return METADATA_NAME in self.metadata_records() or INFO_TOPIC in self._channel_of_topic

    def attachments(self) -> dict[str, tuple[str, bytes]]:
        """Attachments by name: (media type, data)."""
        items = self._linear.attachments if self._linear is not None else self._seeking.iter_attachments()
        return {a.name: (a.media_type, a.data) for a in items}

    # --- messages --------------------------------------------------------------------------
    def _select(self, topics: Iterable[str] | str | None) -> list[str]:
        if isinstance(topics, str):
            topics = [topics]
        if topics is None:
            return [c.topic for c in self.summary.channels.values() if self._decoders[c.id] is not None]
        selected = list(topics)
        for topic in selected:
            channel = self._channel(topic)
            if self._decoders[channel.id] is None:
                raise EpisodeReadError(f"{self.path}: topic {topic!r} cannot be decoded ({self.undecodable[topic]})")
        return selected

    def iter_raw(
        self, topics: Iterable[str] | str | None = None, start: int | None = None, end: int | None = None
    ) -> Iterator[RawMessage]:
        """Messages as stored, in log-time order, within ``[start, end)`` ns, without decoding."""
        wanted = set([topics] if isinstance(topics, str) else topics) if topics is not None else None
        for channel, message in self._iter_records(wanted, start, end):
            schema = self.summary.schemas.get(channel.schema_id)
            yield RawMessage(
                channel.topic, schema.name if schema else "", message.log_time, message.publish_time, message.data
            )

    def decode(self, raw: RawMessage) -> Any:
        """Decode one message from ``iter_raw``; raises if its topic is undecodable or the bytes are bad."""
        decoder = self._decoders[self._channel(raw.topic).id]
        if decoder is None:
            raise EpisodeReadError(
                f"{self.path}: topic {raw.topic!r} cannot be decoded ({self.undecodable[raw.topic]})"
            )
        return decoder(raw.data)

    def messages(
        self, topics: Iterable[str] | str | None = None, start: int | None = None, end: int | None = None
    ) -> Iterator[EpisodeMessage]:
        """Decoded messages in log-time order within ``[start, end)`` ns; all decodable topics by default."""
        selected = set(self._select(topics))
        decoders = self._decoders
        for channel, message in self._iter_records(selected, start, end):
            try:
                decoded = decoders[channel.id](message.data)  # type: ignore[misc]
            except DecodeError as exc:
                raise EpisodeReadError(
                    f"{self.path}: a {channel.topic} message (log_time {message.log_time}) does not decode as "
                    f"{self.type_name(channel.topic)} ({exc}); `reel log check {self.path}` finds every such message"
                ) from exc
            yield EpisodeMessage(channel.topic, message.log_time, message.publish_time, decoded)

    def _iter_records(
        self, topics: set[str] | None, start: int | None, end: int | None
    ) -> Iterator[tuple[Channel, Message]]:
        channels = self.summary.channels
        if self._linear is not None:
            for message in self._linear.messages:
                channel = channels[message.channel_id]
                if topics is not None and channel.topic not in topics:
                    continue
                if (start is not None and message.log_time < start) or (end is not None and message.log_time >= end):
                    continue
                yield channel, message
            return
        messages = self._seeking.iter_messages(
            topics=list(topics) if topics is not None else None, starting_at=start, ending_before=end
        )
        try:
            for _schema, channel, message in messages:
                yield channel, message
        except _DAMAGE as exc:  # a damaged chunk
            raise EpisodeReadError(corrupt(self.path, exc)) from exc

    # --- random access ---------------------------------------------------------------------
    def latest_at(self, topic: str, t: int) -> EpisodeMessage | None:
        """The last message on ``topic`` with log time <= ``t`` ns, or None if there is none."""
        channel = self._channel(topic)
        decoder = self._decoders[channel.id]
        if decoder is None:
            raise EpisodeReadError(f"{self.path}: topic {topic!r} cannot be decoded ({self.undecodable[topic]})")
        if self._linear is not None:
            found = None
            for message in self._linear.messages:
                if message.log_time > t:
                    break
                if message.channel_id == channel.id:
                    found = message
        else:
            found = self._indexed_latest(channel.id, t)
        if found is None:
            return None
        return EpisodeMessage(topic, found.log_time, found.publish_time, decoder(found.data))

    def _indexed_latest(self, channel_id: int, t: int) -> Message | None:
        starts, chunks = self._by_channel.get(channel_id, ([], []))
        best: tuple[int, int, ChunkIndex] | None = None  # (log_time, offset in chunk, chunk)
        # Chunks starting after t cannot help; walk back from the last one that starts by t.
        for i in range(bisect.bisect_right(starts, t) - 1, -1, -1):
            chunk = chunks[i]
            if best is not None and chunk.message_end_time < best[0]:
                break
            entries = self._message_index(chunk, channel_id)
            j = bisect.bisect_right(entries, (t, float("inf"))) - 1
            if j >= 0 and (best is None or entries[j][0] >= best[0]):
                best = (entries[j][0], entries[j][1], chunk)
        if best is None:
            return None
        data = self._chunk_data(best[2])
        stream = ReadDataStream(io.BytesIO(data[best[1] :]))
        stream.read1()
        length = stream.read8()
        return Message.read(stream, length)

    def _message_index(self, chunk: ChunkIndex, channel_id: int) -> list[tuple[int, int]]:
        """The (log time, offset) pairs of ``channel_id``'s messages in ``chunk``, sorted. Unpacked in one C call
        rather than by ``MessageIndex.read``'s read per field, which was most of ``reel view``'s time to plan a
        file."""
        self._file.seek(chunk.message_index_offsets[channel_id] + 1 + 8)
        _channel, size = struct.unpack("<HI", self._file.read(6))
        return sorted(struct.iter_unpack("<QQ", self._file.read(size)))

    def _chunk_data(self, chunk_index: ChunkIndex) -> bytes:
        offset = chunk_index.chunk_start_offset
        data = self._chunk_cache.get(offset)
        if data is None:
            self._file.seek(offset + 1 + 8)
            try:
                chunk = Chunk.read(ReadDataStream(self._file))
                stream, _length = get_chunk_data_stream(chunk)
            except _DAMAGE as exc:
                raise EpisodeReadError(corrupt(self.path, exc)) from exc
            data = stream.read(chunk.uncompressed_size) if chunk.uncompressed_size else b""
            self._chunk_cache[offset] = data
            while len(self._chunk_cache) > self._chunk_cache_size:
                self._chunk_cache.popitem(last=False)
        else:
            self._chunk_cache.move_to_end(offset)
        return data

    # --- conveniences ----------------------------------------------------------------------
    def to_polars(self, topic: str, start: int | None = None, end: int | None = None):
        """One row per message of a low-dimensional topic (see ``roboreel.replay.frames``)."""
        from .frames import messages_to_frame

        return messages_to_frame(self.type_name(topic), self.messages([topic], start, end))

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> EpisodeReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
