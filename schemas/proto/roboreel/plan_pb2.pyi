import datetime

from google.protobuf import timestamp_pb2 as _timestamp_pb2
from . import tensor_pb2 as _tensor_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class ObjectNode(_message.Message):
    __slots__ = ("name", "points", "colors")
    NAME_FIELD_NUMBER: _ClassVar[int]
    POINTS_FIELD_NUMBER: _ClassVar[int]
    COLORS_FIELD_NUMBER: _ClassVar[int]
    name: str
    points: _tensor_pb2.Tensor
    colors: _tensor_pb2.Tensor
    def __init__(self, name: _Optional[str] = ..., points: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ..., colors: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ...) -> None: ...

class HandNode(_message.Message):
    __slots__ = ("contacts", "closed")
    CONTACTS_FIELD_NUMBER: _ClassVar[int]
    CLOSED_FIELD_NUMBER: _ClassVar[int]
    contacts: _tensor_pb2.Tensor
    closed: bool
    def __init__(self, contacts: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ..., closed: _Optional[bool] = ...) -> None: ...

class PointNode(_message.Message):
    __slots__ = ("object", "trajectory")
    OBJECT_FIELD_NUMBER: _ClassVar[int]
    TRAJECTORY_FIELD_NUMBER: _ClassVar[int]
    object: str
    trajectory: _tensor_pb2.Tensor
    def __init__(self, object: _Optional[str] = ..., trajectory: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ...) -> None: ...

class ContactEdge(_message.Message):
    __slots__ = ("a", "b")
    A_FIELD_NUMBER: _ClassVar[int]
    B_FIELD_NUMBER: _ClassVar[int]
    a: str
    b: str
    def __init__(self, a: _Optional[str] = ..., b: _Optional[str] = ...) -> None: ...

class ObjectGraph(_message.Message):
    __slots__ = ("timestamp", "video_id", "keyframe", "frame", "objects", "hand", "points", "contacts")
    TIMESTAMP_FIELD_NUMBER: _ClassVar[int]
    VIDEO_ID_FIELD_NUMBER: _ClassVar[int]
    KEYFRAME_FIELD_NUMBER: _ClassVar[int]
    FRAME_FIELD_NUMBER: _ClassVar[int]
    OBJECTS_FIELD_NUMBER: _ClassVar[int]
    HAND_FIELD_NUMBER: _ClassVar[int]
    POINTS_FIELD_NUMBER: _ClassVar[int]
    CONTACTS_FIELD_NUMBER: _ClassVar[int]
    timestamp: _timestamp_pb2.Timestamp
    video_id: str
    keyframe: int
    frame: int
    objects: _containers.RepeatedCompositeFieldContainer[ObjectNode]
    hand: HandNode
    points: _containers.RepeatedCompositeFieldContainer[PointNode]
    contacts: _containers.RepeatedCompositeFieldContainer[ContactEdge]
    def __init__(self, timestamp: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., video_id: _Optional[str] = ..., keyframe: _Optional[int] = ..., frame: _Optional[int] = ..., objects: _Optional[_Iterable[_Union[ObjectNode, _Mapping]]] = ..., hand: _Optional[_Union[HandNode, _Mapping]] = ..., points: _Optional[_Iterable[_Union[PointNode, _Mapping]]] = ..., contacts: _Optional[_Iterable[_Union[ContactEdge, _Mapping]]] = ...) -> None: ...
