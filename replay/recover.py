"""Turning a ``.part`` file left by a killed recorder into a valid episode.

Every record of every complete chunk is kept, chunk by chunk, with the chunk's original
compression; the cut tail is reported, never guessed at. Without the closing
``roboreel.episode`` record, the metadata is rebuilt from the ``episode/info`` message
(written first by every roboreel recorder) with outcome ``unknown`` and a ``recovered``
mark, so the index shows the episode for what it is. The ``.part`` file is left as it
was: recovery never destroys the evidence.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mcap.records import Attachment, Channel, Chunk, Message, Metadata, Schema
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from roboreel.schemas.episode_meta import INFO_TOPIC, METADATA_NAME, OUTCOME_TOPIC, EpisodeMetadata
from roboreel.schemas.errors import RoboreelError
from roboreel.schemas.mcap_io import LIBRARY, compression_from_name, set_chunk_compression
from roboreel.schemas.messages import EpisodeInfo, EpisodeOutcome

from .salvage import SalvageEnd, iter_salvaged


class RecoveryError(RoboreelError, OSError):
    """The file cannot be recovered; the message says why."""


@dataclass(frozen=True)
class RecoveryReport:
    source: Path
    output: Path
    kept_messages: int
    lost_messages_estimate: int  # from the cut tail's size and the kept messages' mean size
    lost_bytes: int
    chunks: int
    was_complete: bool
    stop_reason: str
    metadata: EpisodeMetadata | None

    def summary(self) -> str:
        if self.was_complete:
            return f"{self.source}: nothing was missing; kept {self.kept_messages} messages in {self.output}"
        about = (
            f"about {self.lost_messages_estimate} messages" if self.kept_messages else "an unknown number of messages"
        )
        return (
            f"{self.source}: kept {self.kept_messages} messages from {self.chunks} complete chunks in {self.output}; "
            f"lost the last {self.lost_bytes} bytes ({about}: {self.stop_reason})"
        )


def default_output(part: Path) -> Path:
    return part.with_suffix("") if part.suffix == ".part" else part.with_name(part.stem + ".recovered.mcap")


class _Copier:
    """Copies records into a new file, mapping schema and channel ids as they appear."""

    def __init__(self, writer: McapWriter) -> None:
        self.writer = writer
        self.schema_ids: dict[int, int] = {0: 0}
        self.channel_ids: dict[int, int] = {}
        self.topics: dict[int, str] = {}
        self.messages = 0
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
    """Write the readable content of ``part`` to ``output`` (default: the name without ``.part``)."""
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
            writer = McapWriter(dst, chunk_size=1 << 62)
            writer.start(profile="", library=f"{LIBRARY} (recovered)")
            copier = _Copier(writer)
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
            if end.good_bytes == 0 or (copier.messages == 0 and not end.complete):
                why = end.error or "empty file"
                raise RecoveryError(f"{part}: {why}; no chunk was completed before it, so nothing can be recovered")
            metadata = _final_metadata(copier, end)
            for name, record in copier.metadata.items():
                if name != METADATA_NAME:
                    writer.add_metadata(name, record)
            if metadata is not None:
                writer.add_metadata(METADATA_NAME, metadata.to_record())
            writer.finish()
        tmp.rename(out)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, RecoveryError):
            raise
        raise RecoveryError(exc.errno, f"cannot recover {part} into {out}: {exc.strerror or exc}") from exc
    mean = copier.payload_bytes / copier.messages if copier.messages else 0
    return RecoveryReport(
        source=part,
        output=out,
        kept_messages=copier.messages,
        lost_messages_estimate=round(end.lost_bytes / mean) if mean and not end.complete else 0,
        lost_bytes=0 if end.complete else end.lost_bytes,
        chunks=chunks,
        was_complete=end.complete,
        stop_reason=end.error or "file ends mid-record",
        metadata=metadata,
    )


def _final_metadata(copier: _Copier, end: SalvageEnd) -> EpisodeMetadata | None:
    record = copier.metadata.get(METADATA_NAME)
    if record is not None:
        return EpisodeMetadata.from_record(record)
    if copier.info is None:
        return None  # a foreign file: keep it as it was
    outcome = copier.outcome.outcome if copier.outcome else "unknown"
    meta = EpisodeMetadata.from_info(copier.info, outcome)
    extra = dict(meta.extra, recovered="true", recovery_note=end.error or "no footer")
    return EpisodeMetadata(**{**meta.__dict__, "extra": extra})
