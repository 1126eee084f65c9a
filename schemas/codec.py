"""Conversions between protobuf fields and the numbers roboreel computes with.

All times are int64 nanoseconds (ARCHITECTURE.md section 3); protobuf messages carry them as
``google.protobuf.Timestamp`` so Foxglove and rerun read them natively.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from google.protobuf.message import Message
from google.protobuf.timestamp_pb2 import Timestamp

from .proto.roboreel.tensor_pb2 import Tensor

_NS = 1_000_000_000


def to_ns(stamp: Timestamp) -> int:
    return stamp.seconds * _NS + stamp.nanos


def set_ns(stamp: Timestamp, ns: int) -> Timestamp:
    stamp.seconds, stamp.nanos = divmod(int(ns), _NS)
    return stamp


def timestamp(ns: int) -> Timestamp:
    return set_ns(Timestamp(), ns)


@lru_cache(maxsize=256)
def _has_timestamp(message_type: type) -> bool:
    return "timestamp" in message_type.DESCRIPTOR.fields_by_name


def message_time_ns(message: Message) -> int | None:
    """The message's own capture time, or None if its type has no ``timestamp`` field."""
    if not _has_timestamp(type(message)):
        return None
    stamp = message.timestamp  # type: ignore[attr-defined]
    return stamp.seconds * _NS + stamp.nanos


def tensor(array: np.ndarray | list | tuple, dtype: str | None = None) -> Tensor:
    """Pack an array as a Tensor (little-endian, row-major)."""
    arr = np.asarray(array, dtype=dtype)
    arr = np.ascontiguousarray(arr, dtype=arr.dtype.newbyteorder("<"))
    return Tensor(dtype=arr.dtype.str, shape=list(arr.shape), data=arr.tobytes())


def array(t: Tensor) -> np.ndarray:
    """Unpack a Tensor; a read-only view on the message's bytes, no copy."""
    if not t.dtype:
        return np.zeros(0)
    return np.frombuffer(t.data, dtype=np.dtype(t.dtype)).reshape(tuple(t.shape))
