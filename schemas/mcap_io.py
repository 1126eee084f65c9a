"""MCAP plumbing shared by everything that writes episode files.

mcap's Writer applies one compression to every chunk. roboreel keeps already-compressed
payloads (JPEG frames, video) in uncompressed chunks and everything else in zstd chunks;
MCAP allows a compression per chunk, but the Python writer only exposes it at
construction, so the choice is switched between flushes here. The name-mangled
attribute is pinned by ``mcap==1.6.*`` and covered by a test that reads back each
chunk's compression.
"""

from __future__ import annotations

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_protobuf.schema import build_file_descriptor_set

from .messages import MessageType

LIBRARY = "roboreel"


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
