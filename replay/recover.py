"""Turning a ``.part`` file left by a killed recorder, or a damaged episode, into a valid episode.

Every record of every intact chunk is kept, chunk by chunk, with the chunk's original
compression, wherever the damage is: a damaged chunk costs that chunk, never the chunks
after it. What was lost is reported (exactly where the file's own indexes say), never
guessed at. Without the closing
``roboreel.episode`` record, the metadata is rebuilt from the ``episode/info`` message
(written first by every roboreel recorder) with outcome ``unknown`` and a ``recovered``
mark, so the index shows the episode for what it is. The ``.part`` file is left as it
was: recovery never destroys the evidence.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, Chunk, Message, Metadata, Schema
from mcap.summary import Summary
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from roboreel.schemas.episode_meta import INFO_TOPIC, METADATA_NAME, OUTCOME_TOPIC, EpisodeMetadata
from roboreel.schemas.errors import RoboreelError
from roboreel.schemas.mcap_io import LIBRARY, compression_from_name, set_chunk_compression
from roboreel.schemas.messages import EpisodeInfo, EpisodeOutcome

from .salvage import BadChunk, SalvageEnd, iter_salvaged, summary_crc_matches


class RecoveryError(RoboreelError, OSError):
    """The file cannot be recovered; the message says why."""


@dataclass(frozen=True)
class RecoveryReport:
    source: Path
    output: Path
    kept_messages: int
    lost_messages: int
    lost_exact: bool  # counted from the file's own indexes; else estimated from the lost bytes
    lost_bytes: int  # in skipped chunks and after the last readable record
    chunks: int  # intact chunks kept
    was_complete: bool  # nothing was lost
    skipped: tuple[BadChunk, ...]
    cut_bytes: int  # bytes after the last readable record (an unfinished record at the end), 0 if none
    stop_reason: str  # why reading stopped early, "" when the data section ended cleanly
    summary_rebuilt: bool  # the source's summary section was damaged or missing
    metadata: EpisodeMetadata | None

    def summary(self) -> str:
        kept = f"{self.source}: kept {self.kept_messages} messages from {self.chunks} intact chunks in {self.output}"
        if self.was_complete:
            rebuilt = "; its damaged summary section was rebuilt" if self.summary_rebuilt else ""
            return f"{self.source}: nothing was missing; kept {self.kept_messages} messages in {self.output}{rebuilt}"
        how_many = f"exactly {self.lost_messages}" if self.lost_exact else f"about {self.lost_messages}"
        where = [f"a damaged chunk at {bad.describe()}" for bad in self.skipped]
        if self.cut_bytes:
            where.append(f"the last {self.cut_bytes} bytes ({self.stop_reason})")
        elif self.stop_reason:
            where.append(self.stop_reason)
        elif not where:  # a writer killed between two records: the file ends after a whole one
            where.append("the file ends after a whole record, without its footer: nothing was cut")
        return f"{kept}; lost {how_many} messages in {self.lost_bytes} bytes: " + "; ".join(where)


def default_output(part: Path) -> Path:
    return part.with_suffix("") if part.suffix == ".part" else part.with_name(part.stem + ".recovered.mcap")


class _Copier:
    """Copies records into a new file, mapping schema and channel ids as they appear."""

    def __init__(self, writer: McapWriter, summary: Summary | None) -> None:
        self.writer = writer
        self.schema_ids: dict[int, int] = {0: 0}
        self.channel_ids: dict[int, int] = {}
        self.topics: dict[int, str] = {}
        self.messages = 0
        self.orphans = 0  # messages whose channel was defined only in a damaged chunk
        if summary is not None:  # the summary repeats every schema and channel: none is lost with its chunk
            for record in (*summary.schemas.values(), *summary.channels.values()):
                self.add(record)
        self.payload_bytes = 0
        self.info: EpisodeInfo | None = None
        self.outcome: EpisodeOutcome | None = None
        self.metadata: dict[str, dict[str, str]] = {}

    def add(self, record: object) -> None:
        if isinstance(record, Schema) and record.id not in self.schema_ids:
            self.schema_ids[record.id] = self.writer.register_schema(record.name, record.encoding, record.data)
        elif isinstance(record, Channel) and record.id not in self.channel_ids:
            self.channel_ids[record.id] = self.writer.register_channel(
                record.topic, record.message_encoding, self.schema_ids[record.schema_id], dict(record.metadata)
            )
            self.topics[record.id] = record.topic
        elif isinstance(record, Message) and record.channel_id not in self.channel_ids:
            self.orphans += 1
        elif isinstance(record, Message):
            self.writer.add_message(
                self.channel_ids[record.channel_id], record.log_time, record.data, record.publish_time, record.sequence
            )
            self.messages += 1
            self.payload_bytes += len(record.data) + 31
            topic = self.topics[record.channel_id]
            if topic == INFO_TOPIC and self.info is None:
                self.info = EpisodeInfo.FromString(record.data)
            elif topic == OUTCOME_TOPIC:
                self.outcome = EpisodeOutcome.FromString(record.data)
        elif isinstance(record, Attachment):
            self.writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type, record.data)
        elif isinstance(record, Metadata):
            self.metadata[record.name] = dict(record.metadata)


def recover(part: str | Path, output: str | Path | None = None, *, overwrite: bool = False) -> RecoveryReport:
    """Write the readable content of ``part`` to ``output`` (default: the name without ``.part``).

    Every intact chunk is kept wherever the damage is, and the records that close an episode
    (its outcome message, its ``roboreel.episode`` record) when they are intact. The loss is
    counted exactly where the file says what it held (its statistics, or a damaged chunk's own
    message indexes), and estimated from the lost bytes where it does not.
    """
    part = Path(part)
    out = Path(output) if output is not None else default_output(part)
    if out.resolve() == part.resolve():
        raise RecoveryError(f"the output {out} would overwrite the file being recovered; pass -o OUT")
    if out.exists() and not overwrite:
        raise RecoveryError(f"{out} already exists; choose another output with -o, or remove it first")
    end = SalvageEnd(0, 0, False)
    tmp = out.with_name(out.name + ".recovering")
    try:
        with open(part, "rb") as src, open(tmp, "wb") as dst:
            summary = _intact_summary(src)
            writer = McapWriter(dst, chunk_size=1 << 62, enable_data_crcs=True)
            writer.start(profile="", library=f"{LIBRARY} (recovered)")
            copier = _Copier(writer, summary)
            current: Chunk | None = None
            chunks = 0
            for record, chunk in iter_salvaged(src, end):
                if chunk is not current:
                    # Close the previous source chunk as one chunk of ours, same compression.
                    if current is not None:
                        set_chunk_compression(writer, compression_from_name(current.compression))
                        writer.flush()
                    current = chunk
                    chunks += chunk is not None
                copier.add(record)
            if current is not None:
                set_chunk_compression(writer, compression_from_name(current.compression))
            else:
                set_chunk_compression(writer, CompressionType.ZSTD)
            if end.good_bytes == 0 or (copier.messages == 0 and end.damaged):
                why = end.error or "empty file"
                raise RecoveryError(f"{part}: {why}; no intact chunk holds a message, so nothing can be recovered")
            lost, exact = _loss(end, copier, summary)
            metadata = _final_metadata(copier, end, lost)
            for name, record in copier.metadata.items():
                if name != METADATA_NAME:
                    writer.add_metadata(name, record)
            if metadata is not None:
                writer.add_metadata(METADATA_NAME, metadata.to_record())
            writer.finish()
            summary_rebuilt = summary is None
        tmp.rename(out)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, RecoveryError):
            raise
        raise RecoveryError(exc.errno, f"cannot recover {part} into {out}: {exc.strerror or exc}") from exc
    cut = end.lost_bytes if not end.complete else 0
    return RecoveryReport(
        source=part,
        output=out,
        kept_messages=copier.messages,
        lost_messages=lost,
        lost_exact=exact,
        lost_bytes=cut + sum(bad.length for bad in end.bad_chunks),
        chunks=chunks,
        was_complete=not end.damaged and lost == 0,
        skipped=tuple(end.bad_chunks),
        cut_bytes=cut,
        stop_reason=end.error,
        summary_rebuilt=summary_rebuilt,
        metadata=metadata,
    )


def _intact_summary(src: BinaryIO) -> Summary | None:
    """The source's summary section when its CRC holds (its schemas, channels and statistics), else None."""
    if not summary_crc_matches(src):
        return None
    src.seek(0)
    try:
        return SeekingReader(src).get_summary()
    except Exception:  # no footer, or a summary that does not parse: recover from the data alone
        return None


def _loss(end: SalvageEnd, copier: _Copier, summary: Summary | None) -> tuple[int, bool]:
    """(messages lost, whether that count is exact)."""
    if summary is not None and summary.statistics is not None:
        return summary.statistics.message_count - copier.messages, True
    counted = sum(bad.messages or 0 for bad in end.bad_chunks) + copier.orphans
    unknown_bytes = sum(bad.length for bad in end.bad_chunks if bad.messages is None)
    if not end.complete:
        unknown_bytes += end.lost_bytes
    if not unknown_bytes:
        return counted, True
    mean = copier.payload_bytes / copier.messages if copier.messages else 0
    return counted + (round(unknown_bytes / mean) if mean else 0), False


def _final_metadata(copier: _Copier, end: SalvageEnd, lost: int) -> EpisodeMetadata | None:
    """The closing record as written when it is intact (marked recovered if data was lost), else rebuilt from
    ``episode/info`` with the outcome the episode recorded, or ``unknown``."""
    record = copier.metadata.get(METADATA_NAME)
    if record is not None:
        meta = EpisodeMetadata.from_record(record)
        if not lost and not end.bad_chunks:
            return meta
    elif copier.info is None:
        return None  # a foreign file: keep it as it was
    else:
        meta = EpisodeMetadata.from_info(copier.info, copier.outcome.outcome if copier.outcome else "unknown")
    damage = [f"damaged chunk at bytes {bad.offset}..{bad.offset + bad.length}" for bad in end.bad_chunks]
    note = "; ".join([*damage, end.error or ("" if end.complete else "no footer")]).strip("; ")
    extra = dict(meta.extra, recovered="true", recovery_note=note or "rebuilt summary", lost_messages=str(lost))
    return EpisodeMetadata(**{**meta.__dict__, "extra": extra})
