"""MCAP plumbing shared by everything that writes episode files.

mcap's Writer applies one compression to every chunk. roboreel keeps already-compressed
payloads (JPEG frames, video) in uncompressed chunks and everything else in zstd chunks;
MCAP allows a compression per chunk, but the Python writer only exposes it at
construction, so the choice is switched between flushes here. The name-mangled
attribute is pinned by ``mcap==1.6.*`` and covered by a test that reads back each
chunk's compression.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_protobuf.schema import build_file_descriptor_set

from .messages import MessageType

LIBRARY = "roboreel"
#: A Message record's opcode, length, channel id, sequence, log time and publish time (MCAP spec), then the data.
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE_FIELDS = 2 + 4 + 8 + 8
#: Bytes a Message record adds to its data (opcode, length and the fields above).
MESSAGE_OVERHEAD = _MESSAGE_HEAD.size
#: One pending message: channel id, log time, publish time, data, sequence.
PendingMessage = tuple[int, int, int, bytes, int]


def set_chunk_compression(writer: McapWriter, compression: CompressionType) -> None:
    """Compression for the chunks the writer finalises from now on."""
    writer._Writer__compression = compression  # type: ignore[attr-defined]


def compression_from_name(name: str) -> CompressionType:
    return {"": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}[name]


def register_protobuf_schema(writer: McapWriter, message_type: MessageType) -> int:
    """Register ``message_type`` with its full FileDescriptorSet, as Foxglove expects."""
    return writer.register_schema(
        name=message_type.DESCRIPTOR.full_name,
        encoding="protobuf",
        data=build_file_descriptor_set(message_type).SerializeToString(),
    )


def add_messages(writer: McapWriter, messages: Sequence[PendingMessage]) -> None:
    """Append ``messages`` to the writer's open chunk, as ``Writer.add_message`` does one at a time.

    Each message becomes the same Message record, message-index entry and statistics counts,
    and the chunk is then finalised by the writer's own ``flush``; only the per-message Python
    work is done in one pass (one struct per record instead of a record object, seven small
    writes and two min/max updates), which took most of a recorder's time per message. The
    writer must have been made with chunking and its automatic chunk cut disabled (a huge
    ``chunk_size``): the caller decides where chunks end. ``tests/test_episode_io.py`` and
    ``reel log check`` verify the records, indexes, statistics and CRCs this writes.
    """
    if not messages:
        return
    builder = writer._Writer__chunk_builder  # type: ignore[attr-defined]
    stats = writer._Writer__statistics  # type: ignore[attr-defined]
    buffer = builder.record_writer._buffer
    write, tell = buffer.write, buffer.tell
    indices, counts, head = builder.message_indices, stats.channel_message_counts, _MESSAGE_HEAD.pack
    first = last = messages[0][1]
    for channel_id, log_time, publish_time, data, sequence in messages:
        index = indices.get(channel_id)
        if index is None:
            index = indices[channel_id] = MessageIndex(channel_id=channel_id, records=[])
        index.records.append((log_time, tell()))
        write(head(Opcode.MESSAGE, _MESSAGE_FIELDS + len(data), channel_id, sequence, log_time, publish_time))
        write(data)
        counts[channel_id] += 1
        if log_time < first:
            first = log_time
        elif log_time > last:
            last = log_time
    builder.message_start_time = first if builder.num_messages == 0 else min(builder.message_start_time, first)
    builder.message_end_time = max(builder.message_end_time, last)
    builder.num_messages += len(messages)
    stats.message_start_time = first if stats.message_count == 0 else min(stats.message_start_time, first)
    stats.message_end_time = max(stats.message_end_time, last)
    stats.message_count += len(messages)
