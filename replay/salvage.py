"""Reading MCAP records from a file that may end anywhere.

A recorder killed mid-episode leaves a ``.part`` file with no summary or footer, and
possibly a last record cut in half. mcap's StreamReader reads such a file record by
record until it runs out; this module adds the two things the callers need on top:
where the readable part ends and why, so the reader, the recovery and the checker
all treat a damaged file the same way.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import BinaryIO

from mcap.exceptions import EndOfFile
from mcap.records import Chunk, DataEnd, Footer, McapRecord
from mcap.stream_reader import StreamReader, breakup_chunk

_MAGIC = b"\x89MCAP0\r\n"


@dataclass
class SalvageEnd:
    """Where and why reading stopped."""

    good_bytes: int  # bytes from the start of the file that were read as whole records
    total_bytes: int
    complete: bool  # a footer was reached: nothing is missing
    error: str = ""

    @property
    def lost_bytes(self) -> int:
        return self.total_bytes - self.good_bytes


def iter_salvaged(file: BinaryIO, end: SalvageEnd) -> Iterator[tuple[McapRecord, Chunk | None]]:
    """Yield ``(record, chunk it came from or None)`` for every readable data-section record.

    ``end`` is filled in as reading stops. Chunks are checked against their CRC before
    any of their records is yielded, so a chunk is either kept whole or not at all.
    """
    file.seek(0, 2)
    end.total_bytes = file.tell()
    file.seek(0)
    if file.read(len(_MAGIC)) != _MAGIC:
        end.error = "not an MCAP file (bad magic bytes)"
        return
    end.good_bytes = len(_MAGIC)
    records = StreamReader(file, skip_magic=True, emit_chunks=True).records
    while True:
        try:
            record = next(records)
            inner = breakup_chunk(record, validate_crc=True) if isinstance(record, Chunk) else None
        except StopIteration:
            end.complete = True
            return
        except EndOfFile:
            end.error = f"the file ends inside a record after byte {end.good_bytes} (cut while writing)"
            return
        except Exception as exc:  # any parse failure marks the end of the readable data
            end.error = f"unreadable record after byte {end.good_bytes}: {type(exc).__name__}: {exc}".rstrip(": ")
            return
        end.good_bytes = file.tell()
        if inner is None:
            if isinstance(record, (DataEnd, Footer)):  # the summary after it repeats the data's index
                end.complete = True
                return
            yield record, None
        else:
            for item in inner:
                yield item, record
