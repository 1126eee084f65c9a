"""Reading MCAP records from a file that may be cut short or damaged anywhere.

A recorder killed mid-episode leaves a ``.part`` file with no summary or footer, and
possibly a last record cut in half; a bad disk or a bad copy flips bytes inside a chunk.
mcap's StreamReader reads a file record by record; this module adds what the callers need
on top, so the reader, the recovery, the checker and the index all treat damage the same way:

- a chunk whose CRC (or decompression) fails is skipped whole, named with its byte offset
  and, from the message indexes written after it, the exact number of messages it held;
  reading goes on with the next record, so one bad chunk costs exactly that chunk;
- a record whose framing is broken (a flipped length) is skipped up to the next record that
  reads whole and checks out (a chunk whose CRC matches, or one of the records that close
  an episode), found by scanning forward: the one place where bytes are read by hand,
  because no reader can go past damage it cannot frame;
- where the readable part ends, and whether the file ends inside a record (cut) or after
  a whole one (the writer never wrote its footer).
"""

from __future__ import annotations

import io
import itertools
import mmap
import os
import re
import struct
import zlib
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Chunk, DataEnd, Footer, McapRecord, MessageIndex
from mcap.stream_reader import StreamReader, breakup_chunk, get_chunk_data_stream

_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_RECORD = 1 + 8 + 8 + 8 + 4  # opcode, length, summary start, summary offset start, CRC
_DATA_END_RECORD = 1 + 8 + 4  # opcode, length, the data section's CRC
_CRC_BLOCK = 8 << 20  # bytes read at a time for the data section's CRC
#: Records a forward scan may resume at: those that carry a CRC, or that close an episode.
_RESUME_AT_PATTERN = re.compile(b"[%b]" % bytes([Opcode.CHUNK, Opcode.ATTACHMENT, Opcode.METADATA, Opcode.DATA_END]))


@dataclass(frozen=True)
class BadChunk:
    """A run of bytes that was skipped: one chunk that fails its check, or damage up to the next good record."""

    offset: int  # where the skipped bytes start
    length: int
    why: str
    messages: int | None  # exactly how many messages it held, when its message indexes say; None if unknown

    def describe(self) -> str:
        held = f"{self.messages} messages" if self.messages is not None else "an unknown number of messages"
        return f"bytes {self.offset}..{self.offset + self.length} ({held}): {self.why}"


@dataclass
class SalvageEnd:
    """Where and why reading stopped, and what was skipped on the way."""

    good_bytes: int  # bytes from the start of the file up to the end of the last record read
    total_bytes: int
    complete: bool  # the data section's end (or the footer) was reached: nothing is missing at the end
    error: str = ""  # why reading stopped early ("" when it did not)
    bad_chunks: list[BadChunk] = field(default_factory=list)
    cut: bool = False  # the file ends inside a record

    @property
    def lost_bytes(self) -> int:
        """Bytes after the last readable record."""
        return self.total_bytes - self.good_bytes

    @property
    def damaged(self) -> bool:
        return bool(self.bad_chunks) or not self.complete


def iter_salvaged(
    file: BinaryIO, end: SalvageEnd, *, open_chunks: bool = True
) -> Iterator[tuple[McapRecord, Chunk | None]]:
    """Yield ``(record, chunk it came from or None)`` for every readable data-section record.

    ``end`` is filled in as reading goes. Chunks are checked against their CRC before any of
    their records is yielded, so a chunk is either kept whole or skipped whole; message
    index records are consumed here (they count what a skipped chunk held). Without
    ``open_chunks``, chunks are only checked (decompressed and their CRC computed), and
    their records are neither parsed nor yielded: a check of the whole file at a fraction
    of the cost.
    """
    file.seek(0, 2)
    end.total_bytes = file.tell()
    file.seek(0)
    if file.read(len(_MAGIC)) != _MAGIC:
        end.error = "not an MCAP file (bad magic bytes)" if end.total_bytes else "an empty file (0 bytes)"
        return
    end.good_bytes = len(_MAGIC)
    records = StreamReader(file, skip_magic=True, emit_chunks=True).records
    skipped: BadChunk | None = None  # the last bad chunk, whose message indexes may follow
    while True:
        start = end.good_bytes
        try:
            record = next(records)
        except StopIteration:
            end.complete = True
            return
        except EndOfFile:
            if start >= end.total_bytes:
                return  # the file ends after a whole record: the writer stopped before its footer, nothing was cut
            resume = _resume_offset(file, start)
            if resume is None:
                end.cut = True
                end.error = f"the file ends inside a record after byte {start} (cut while writing)"
                return
            records, skipped = _skip_to(file, resume, start, end, "a record cut short"), None
            continue
        except Exception as exc:  # the record's framing is damaged: look for the next good record
            resume = _resume_offset(file, start)
            why = f"unreadable record: {type(exc).__name__}: {exc}".rstrip(": ")
            if resume is None:
                end.error = f"{why} after byte {start}, and no readable record after it"
                return
            records, skipped = _skip_to(file, resume, start, end, why), None
            continue
        end.good_bytes = file.tell()
        if isinstance(record, MessageIndex):
            if skipped is not None:  # the bad chunk's own index: what it held
                skipped = _count(end, skipped, len(record.records))
            continue
        skipped = None
        if isinstance(record, Chunk):
            try:
                inner = breakup_chunk(record, validate_crc=True) if open_chunks else _checked(record)
            except Exception as exc:
                skipped = BadChunk(start, end.good_bytes - start, _chunk_failure(exc), None)
                end.bad_chunks.append(skipped)
                continue
            for item in inner:
                yield item, record
        elif isinstance(record, (DataEnd, Footer)):  # the summary after it repeats the data's index
            end.complete = True
            return
        else:
            yield record, None


def _checked(chunk: Chunk) -> list[McapRecord]:
    """Decompress ``chunk`` and check its CRC (raising as ``breakup_chunk`` does), without parsing its records."""
    get_chunk_data_stream(chunk, validate_crc=True)
    return []


def _chunk_failure(exc: Exception) -> str:
    if "crc" in str(exc).lower():
        return "damaged bytes: the chunk's CRC does not match"
    return f"damaged bytes: the chunk does not decompress ({type(exc).__name__}: {exc})"


def _count(end: SalvageEnd, chunk: BadChunk, more: int) -> BadChunk:
    counted = BadChunk(chunk.offset, chunk.length, chunk.why, (chunk.messages or 0) + more)
    end.bad_chunks[-1] = counted
    return counted


def _skip_to(file: BinaryIO, resume: int, start: int, end: SalvageEnd, why: str) -> Iterator[McapRecord]:
    end.bad_chunks.append(BadChunk(start, resume - start, why, None))
    end.good_bytes = resume
    file.seek(resume)
    return StreamReader(file, skip_magic=True, emit_chunks=True).records


def _resume_offset(file: BinaryIO, damaged_at: int) -> int | None:
    """The offset of the first record after ``damaged_at`` that reads whole and checks out, or None."""
    size = file.seek(0, 2)
    if size <= damaged_at + 1:
        return None
    with mmap.mmap(file.fileno(), 0, access=mmap.ACCESS_READ) as data:
        for candidate in _RESUME_AT_PATTERN.finditer(data, damaged_at + 1, size - 9):  # type: ignore[call-overload]
            if _record_checks_out(data, candidate.start(), size):
                return candidate.start()
    return None


def _record_checks_out(data: mmap.mmap, at: int, size: int) -> bool:
    """Whether a record starting at ``at`` parses whole (chunks: its CRC matches) and is followed by a record
    header that fits in the file."""
    length = struct.unpack_from("<Q", data, at + 1)[0]
    after = at + 9 + length
    if after + 9 > size or length > 1 << 34:
        return False
    if after < size - 8 and (data[after] == 0 or struct.unpack_from("<Q", data, after + 1)[0] > size - after):
        return False
    file = _View(data, at)
    try:
        record = next(StreamReader(file, skip_magic=True, emit_chunks=True).records)  # type: ignore[arg-type]
        if file.tell() != after:
            return False
        if isinstance(record, Chunk):
            breakup_chunk(record, validate_crc=True)
        return True
    except Exception:
        return False


class _View:
    """A read-only file over an mmap from an offset, for trying a record at a candidate position."""

    def __init__(self, data: mmap.mmap, start: int) -> None:
        self._data, self._pos = data, start

    def read(self, n: int = -1) -> bytes:
        stop = len(self._data) if n < 0 else min(len(self._data), self._pos + n)
        out = self._data[self._pos : stop]
        self._pos = stop
        return out

    def tell(self) -> int:
        return self._pos


def _footer(file: BinaryIO) -> tuple[int, int, int, int] | None:
    """The footer record just before the closing magic: (where it starts, summary start, summary offset start,
    summary CRC); None when the file is too short for one or the record there is not a footer."""
    if file.seek(0, 2) < _FOOTER_RECORD + 2 * len(_MAGIC):
        return None
    footer_start = file.seek(-(_FOOTER_RECORD + len(_MAGIC)), 2)
    opcode, _length, summary_start, summary_offset_start, crc = struct.unpack("<BQQQI", file.read(_FOOTER_RECORD))
    return None if opcode != Opcode.FOOTER else (footer_start, summary_start, summary_offset_start, crc)


def summary_crc_matches(file: BinaryIO) -> bool:
    """Whether the footer's CRC over the summary section holds (the mcap reader does not check it); True when the
    file has no summary or was written without the CRC."""
    footer = _footer(file)
    if footer is None:
        return True
    footer_start, summary_start, summary_offset_start, crc = footer
    if crc == 0 or summary_start == 0 or summary_start > footer_start:
        return True
    file.seek(summary_start)
    summary = file.read(footer_start - summary_start)
    computed = zlib.crc32(
        struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start), zlib.crc32(summary)
    )
    return computed == crc


def _data_end(file: BinaryIO) -> tuple[int, int] | None:
    """Where the data section ends and the CRC its DataEnd record holds, placed by the footer; None when there is
    no CRC to check: no footer, no DataEnd record there, or one written without a CRC (0)."""
    footer = _footer(file)
    if footer is None:
        return None
    footer_start, summary_start, _offsets, _crc = footer
    at = (summary_start or footer_start) - _DATA_END_RECORD
    if at < len(_MAGIC):
        return None
    file.seek(at)
    opcode, length, crc = struct.unpack("<BQI", file.read(_DATA_END_RECORD))
    return (at, crc) if opcode == Opcode.DATA_END and length == 4 and crc != 0 else None


def _data_crc_holds(fd: int, end: int, crc: int) -> bool:
    """Whether the CRC of the file's bytes before ``end`` is ``crc`` (read in blocks: zlib lets go of the GIL)."""
    computed = 0
    try:
        for offset in range(0, end, _CRC_BLOCK):
            computed = zlib.crc32(os.pread(fd, min(_CRC_BLOCK, end - offset), offset), computed)
    except OSError:  # unreadable: not intact
        return False
    return computed == crc


def data_crc_matches(file: BinaryIO) -> bool | None:
    """Whether the data section's CRC (its DataEnd record's, which mcap's reader does not check) holds; None when
    the file carries none (a writer without data CRCs, or no footer to find it by)."""
    data_end = _data_end(file)
    return None if data_end is None else _data_crc_holds(file.fileno(), *data_end)


#: Why a file whose data section fails its CRC, with every chunk intact, is damaged.
DATA_CRC_FAILS = "the data section fails its CRC outside every chunk (a message index or a record between chunks)"


@dataclass(frozen=True)
class FileDamage:
    """What one read of a whole file found: the data section's damage and whether the summary is intact."""

    end: SalvageEnd
    summary_ok: bool
    data_ok: bool = True  # the data section's CRC holds, or the file carries none

    @property
    def damaged(self) -> bool:
        return self.end.damaged or not self.summary_ok or not self.data_ok

    @property
    def unexplained_data_crc(self) -> bool:
        """The data section fails its CRC though no chunk does: the damage is between the chunks."""
        return not self.data_ok and not self.end.bad_chunks and self.end.complete

    def describe(self) -> str:
        """One sentence: what is wrong, most serious first."""
        parts = [f"corrupt chunk at {bad.describe()}" for bad in self.end.bad_chunks]
        if not self.end.complete:
            parts.append(self.end.error or "no footer: the writer never closed it")
        if self.unexplained_data_crc:
            parts.append(DATA_CRC_FAILS)
        if not self.summary_ok:
            parts.append("the summary section fails its CRC (the index of the file is damaged)")
        return "; ".join(parts)


@dataclass
class Segment:
    """A stretch of a file's log times, ``[start_ns, end_ns)`` (None: open at that end), and the checks of the
    chunks that hold any of its messages: a reader of the stretch touches those chunks and no others."""

    start_ns: int | None = None
    end_ns: int | None = None
    checks: list[Future[bool]] = field(default_factory=list)

    def intact(self) -> bool:
        """Whether every chunk of the stretch is intact (waits for their checks)."""
        return all(check.result() for check in self.checks)

    def checked(self) -> bool:
        """Whether every chunk of the stretch has been checked already, and is intact (does not wait)."""
        return all(check.done() for check in self.checks) and self.intact()


class IndexCheck:
    """A file checked by its own index: it ends in its magic after a footer whose summary's CRC holds, and every
    chunk the summary lists is where it says, decompresses and matches its CRC. The message indexes beside the
    chunks are not read, which is most of ``check_file``'s cost.

    A file whose writer kept the data section's CRC (every roboreel episode) is checked by that first: one pass of
    zlib over the compressed bytes, several times cheaper than decompressing every chunk. Only when it fails, or
    the file carries none, are the chunks checked one by one, which says where the damage is.

    The checks run on every core, in order of time, while the caller goes on: ``segments`` splits the file's log
    times into stretches, each with the checks of the chunks it touches, so a reader can take the first stretch as
    soon as its chunks are checked while the later ones are still being checked. Use ``by_index`` to make one; a
    file without a usable index has none."""

    def __init__(self, file: BinaryIO, chunks: list, stretches: int, data_end: tuple[int, int] | None = None) -> None:
        fd = file.fileno()
        # zlib, zstd and lz4 let go of the GIL; each chunk is read (pread: no shared file position) only by the
        # worker that checks it, so one chunk at a time per core is in memory
        self._pool = ThreadPoolExecutor(max_workers=os.cpu_count() or 1, thread_name_prefix="check chunks")
        self.data_crc = None if data_end is None else self._pool.submit(_data_crc_holds, fd, *data_end)
        chunks = sorted(chunks, key=lambda c: (c.message_start_time, c.chunk_start_offset))
        checks = [self._pool.submit(self._chunk, fd, c.chunk_start_offset, c.chunk_length) for c in chunks]
        starts = [c.message_start_time for c in chunks]
        bounds = sorted({starts[len(starts) * k // stretches] for k in range(1, stretches)} - {starts[0]})
        edges = [None, *bounds, None]
        self.segments = [
            Segment(lo, hi, [check for c, check in zip(chunks, checks, strict=True)
                             if (hi is None or c.message_start_time < hi) and (lo is None or c.message_end_time >= lo)])
            for lo, hi in itertools.pairwise(edges)
        ]  # fmt: skip

    def _chunk(self, fd: int, offset: int, length: int) -> bool:
        return (self.data_crc is not None and self.data_crc.result()) or _chunk_at(fd, offset, length)

    def intact(self) -> bool:
        return all(segment.intact() for segment in self.segments)

    def damaged_between_chunks(self) -> bool:
        """Every chunk is intact but the data section fails its CRC (waits for the checks)."""
        return self.intact() and self.data_crc is not None and not self.data_crc.result()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> IndexCheck:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @classmethod
    def by_index(cls, file: BinaryIO, stretches: int = 1) -> IndexCheck | None:
        """The check of ``file`` by its index, begun; None when the file has no index to go by (no footer, a summary
        that fails its CRC or was written without one, a cut end): then ``check_file`` says what is wrong."""
        footer = _footer(file)
        if footer is None:
            return None
        file.seek(-len(_MAGIC), 2)
        if file.read(len(_MAGIC)) != _MAGIC:
            return None
        _start, summary_start, _offsets, crc = footer
        if summary_start == 0 or crc == 0 or not summary_crc_matches(file):
            return None
        try:
            file.seek(0)
            summary = make_reader(file).get_summary()
        except Exception:  # anything unreadable: the file is looked at closely
            return None
        if summary is None or not summary.chunk_indexes:
            return None
        return cls(file, summary.chunk_indexes, max(1, min(stretches, len(summary.chunk_indexes))), _data_end(file))


def intact_by_index(file: BinaryIO) -> bool:
    """Whether ``file`` is whole by its own index (``IndexCheck``). False means nothing but "look closer"
    (``check_file`` says what is wrong)."""
    check = IndexCheck.by_index(file)
    if check is None:
        return False
    with check:
        return check.intact()


def _chunk_at(fd: int, offset: int, length: int) -> bool:
    try:
        return _chunk_intact(os.pread(fd, length, offset))
    except Exception:  # anything unreadable: not intact
        return False


def _chunk_intact(record: bytes) -> bool:
    """Whether ``record`` (a whole chunk record, opcode and length first) decompresses to its CRC."""
    if len(record) < 9:
        return False
    opcode, length = struct.unpack_from("<BQ", record)
    if opcode != Opcode.CHUNK or 9 + length != len(record):
        return False
    get_chunk_data_stream(Chunk.read(ReadDataStream(io.BytesIO(record[9:]))), validate_crc=True)
    return True


def check_file(file: BinaryIO) -> FileDamage:
    """Read every record of ``file``, checking every chunk's CRC, the summary's and the data section's."""
    end = SalvageEnd(0, 0, False)
    for _ in iter_salvaged(file, end, open_chunks=False):
        pass
    return FileDamage(end, summary_crc_matches(file), data_crc_matches(file) is not False)
