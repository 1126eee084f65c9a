import datetime

from google.protobuf import timestamp_pb2 as _timestamp_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class PredicateValue(_message.Message):
    __slots__ = ("predicate", "value")
    PREDICATE_FIELD_NUMBER: _ClassVar[int]
    VALUE_FIELD_NUMBER: _ClassVar[int]
    predicate: str
    value: bool
    def __init__(self, predicate: _Optional[str] = ..., value: _Optional[bool] = ...) -> None: ...

class TaskStatus(_message.Message):
    __slots__ = ("timestamp", "task_id", "predicates", "success")
    TIMESTAMP_FIELD_NUMBER: _ClassVar[int]
    TASK_ID_FIELD_NUMBER: _ClassVar[int]
    PREDICATES_FIELD_NUMBER: _ClassVar[int]
    SUCCESS_FIELD_NUMBER: _ClassVar[int]
    timestamp: _timestamp_pb2.Timestamp
    task_id: str
    predicates: _containers.RepeatedCompositeFieldContainer[PredicateValue]
    success: bool
    def __init__(self, timestamp: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., task_id: _Optional[str] = ..., predicates: _Optional[_Iterable[_Union[PredicateValue, _Mapping]]] = ..., success: _Optional[bool] = ...) -> None: ...

class SkillSegment(_message.Message):
    __slots__ = ("timestamp", "episode_id", "start", "end", "skill_index", "label")
    TIMESTAMP_FIELD_NUMBER: _ClassVar[int]
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    START_FIELD_NUMBER: _ClassVar[int]
    END_FIELD_NUMBER: _ClassVar[int]
    SKILL_INDEX_FIELD_NUMBER: _ClassVar[int]
    LABEL_FIELD_NUMBER: _ClassVar[int]
    timestamp: _timestamp_pb2.Timestamp
    episode_id: str
    start: _timestamp_pb2.Timestamp
    end: _timestamp_pb2.Timestamp
    skill_index: int
    label: str
    def __init__(self, timestamp: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., episode_id: _Optional[str] = ..., start: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., end: _Optional[_Union[datetime.datetime, _timestamp_pb2.Timestamp, _Mapping]] = ..., skill_index: _Optional[int] = ..., label: _Optional[str] = ...) -> None: ...
