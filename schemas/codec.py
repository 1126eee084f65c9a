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
def _time_field(message_type: type) -> str | None:
    """``timestamp``, or ``transforms`` for a type whose stamps are its transforms' (foxglove.FrameTransforms)."""
    fields = message_type.DESCRIPTOR.fields_by_name
    if "timestamp" in fields:
        return "timestamp"
    return "transforms" if "transforms" in fields else None


def message_time_ns(message: Message) -> int | None:
    """The message's own capture time: its ``timestamp``, or its first transform's (a FrameTransforms message
    stamps each transform, all with the same time when a driver publishes them together); None when it has none."""
    field = _time_field(type(message))
    if field is None:
        return None
    if field == "transforms":
        transforms = message.transforms  # type: ignore[attr-defined]
        if not transforms:
            return None
        stamp = transforms[0].timestamp
    else:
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
