import datetime

from google.protobuf import timestamp_pb2 as _timestamp_pb2
from . import tensor_pb2 as _tensor_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Action(_message.Message):
    __slots__ = ("timestamp", "space", "values", "gripper", "obs_stamp", "source")
    TIMESTAMP_FIELD_NUMBER: _ClassVar[int]
    SPACE_FIELD_NUMBER: _ClassVar[int]
    VALUES_FIELD_NUMBER: _ClassVar[int]
    GRIPPER_FIELD_NUMBER: _ClassVar[int]
    OBS_STAMP_FIELD_NUMBER: _ClassVar[int]
    SOURCE_FIELD_NUMBER: _ClassVar[int]
    timestamp: _timestamp_pb2.Timestamp
    space: str
    values: _containers.RepeatedScalarFieldContainer[float]
    gripper: float
    obs_stamp: _timestamp_pb2.Timestamp
    source: str
    def __init__(self, timestamp: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., space: _Optional[str] = ..., values: _Optional[_Iterable[float]] = ..., gripper: _Optional[float] = ..., obs_stamp: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., source: _Optional[str] = ...) -> None: ...

class PolicyOutput(_message.Message):
    __slots__ = ("timestamp", "action", "skill_index", "subgoal", "attention", "obs_stamp")
    TIMESTAMP_FIELD_NUMBER: _ClassVar[int]
    ACTION_FIELD_NUMBER: _ClassVar[int]
    SKILL_INDEX_FIELD_NUMBER: _ClassVar[int]
    SUBGOAL_FIELD_NUMBER: _ClassVar[int]
    ATTENTION_FIELD_NUMBER: _ClassVar[int]
    OBS_STAMP_FIELD_NUMBER: _ClassVar[int]
    timestamp: _timestamp_pb2.Timestamp
    action: Action
    skill_index: int
    subgoal: _tensor_pb2.Tensor
    attention: _tensor_pb2.Tensor
    obs_stamp: _timestamp_pb2.Timestamp
    def __init__(self, timestamp: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., action: _Optional[_Union[Action, _Mapping]] = ..., skill_index: _Optional[int] = ..., subgoal: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ..., attention: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ..., obs_stamp: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ...) -> None: ...
