"""Every message type roboreel speaks, by protobuf full name.

Foxglove's well-known schemas are used wherever one fits, so episodes open in Foxglove
and rerun without our code; our own types fill the gaps (ARCHITECTURE.md section 2).
"""

from __future__ import annotations

from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.CompressedVideo_pb2 import CompressedVideo
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.JointState_pb2 import JointState
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from google.protobuf.message import Message

from .proto.roboreel.action_pb2 import Action, PolicyOutput
from .proto.roboreel.episode_pb2 import EpisodeInfo, EpisodeOutcome
from .proto.roboreel.plan_pb2 import ObjectGraph
from .proto.roboreel.sim_pb2 import ObjectState, ObjectStates, SimState
from .proto.roboreel.task_pb2 import PredicateValue, SkillSegment, TaskStatus
from .proto.roboreel.teleop_pb2 import TeleopCommand
from .proto.roboreel.tensor_pb2 import Tensor

MessageType = type[Message]

#: Top-level message types that may travel on a topic, keyed by full name.
MESSAGE_TYPES: dict[str, MessageType] = {
    cls.DESCRIPTOR.full_name: cls
    for cls in (
        CameraCalibration,
        CompressedImage,
        CompressedVideo,
        FrameTransform,
        FrameTransforms,
        JointStates,
        Log,
        PointCloud,
        PoseInFrame,
        PosesInFrame,
        RawImage,
        Action,
        PolicyOutput,
        EpisodeInfo,
        EpisodeOutcome,
        ObjectStates,
        SimState,
        TaskStatus,
        SkillSegment,
        ObjectGraph,
        TeleopCommand,
    )
}

#: Payloads that are already compressed: chunk compression would only burn CPU on them.
PRECOMPRESSED_TYPES: frozenset[str] = frozenset({"foxglove.CompressedImage", "foxglove.CompressedVideo"})
#: Large raw arrays (frames, clouds): kept out of state chunks so state reads stay cheap.
BULK_TYPES: frozenset[str] = frozenset({"foxglove.RawImage", "foxglove.PointCloud"})


def lane_of(type_name: str) -> str:
    """Which chunk stream an episode writer puts a message type in: state, bulk or precompressed."""
    if type_name in PRECOMPRESSED_TYPES:
        return "precompressed"
    return "bulk" if type_name in BULK_TYPES else "state"


__all__ = [
    "BULK_TYPES",
    "MESSAGE_TYPES",
    "PRECOMPRESSED_TYPES",
    "Action",
    "CameraCalibration",
    "CompressedImage",
    "CompressedVideo",
    "EpisodeInfo",
    "EpisodeOutcome",
    "FrameTransform",
    "FrameTransforms",
    "JointState",
    "JointStates",
    "Log",
    "MessageType",
    "ObjectGraph",
    "ObjectState",
    "ObjectStates",
    "PointCloud",
    "PolicyOutput",
    "Pose",
    "PoseInFrame",
    "PosesInFrame",
    "PredicateValue",
    "RawImage",
    "SimState",
    "SkillSegment",
    "TaskStatus",
    "TeleopCommand",
    "Tensor",
    "lane_of",
]
