"""The one place that says which message type travels on which topic.

Topic names are Zenoh key expressions and MCAP topics at once (ARCHITECTURE.md section 2).
Patterns use Zenoh's wildcards: ``*`` matches one path segment, ``**`` any number of
segments. The episode writer, the reader and the Zenoh transport all ask this registry,
so a topic can never carry two types in two places.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from .errors import RoboreelError
from .messages import MESSAGE_TYPES, MessageType


class UnknownTopicError(RoboreelError, KeyError):
    """A topic that no registry pattern matches."""

    def __str__(self) -> str:  # KeyError quotes its argument; this is a sentence
        return str(self.args[0])


class TopicTypeError(RoboreelError, TypeError):
    """A message of one type sent to a topic registered for another."""


@dataclass(frozen=True)
class TopicPattern:
    pattern: str
    type_name: str
    description: str

    @property
    def message_type(self) -> MessageType:
        return MESSAGE_TYPES[self.type_name]


def _segments_match(pattern: tuple[str, ...], topic: tuple[str, ...]) -> bool:
    if not pattern:
        return not topic
    head, rest = pattern[0], pattern[1:]
    if head == "**":
        return any(_segments_match(rest, topic[i:]) for i in range(len(topic) + 1))
    if not topic:
        return False
    return (head == "*" or head == topic[0]) and _segments_match(rest, topic[1:])


def topic_matches(pattern: str, topic: str) -> bool:
    """Whether ``topic`` matches the key-expression ``pattern`` (``*`` and ``**`` wildcards)."""
    return _segments_match(tuple(pattern.split("/")), tuple(topic.split("/")))


# The first matching pattern wins, so specific patterns come before general ones.
DEFAULT_TOPICS: tuple[TopicPattern, ...] = (
    TopicPattern("episode/info", "roboreel.EpisodeInfo", "what the episode is (first message)"),
    TopicPattern("episode/outcome", "roboreel.EpisodeOutcome", "how the episode ended (last message)"),
    TopicPattern("teleop/command", "roboreel.TeleopCommand", "raw operator device input"),
    TopicPattern("teleop/action", "roboreel.Action", "the operator's own command where the robot's was perturbed"),
    TopicPattern("annotations/skills", "roboreel.SkillSegment", "skill segments"),
    TopicPattern("annotations/plan", "roboreel.ObjectGraph", "an imitation plan's object graph, one a keyframe"),
    TopicPattern("*/joint_states", "foxglove.JointStates", "arm joint positions/velocities/efforts"),
    TopicPattern("*/gripper", "foxglove.JointStates", "gripper finger state"),
    TopicPattern("*/ee_pose", "foxglove.PoseInFrame", "end-effector (TCP) pose in the base frame"),
    TopicPattern("*/tf", "foxglove.FrameTransforms", "kinematic frame transforms"),
    TopicPattern("*/action", "roboreel.Action", "the action applied at each control step"),
    TopicPattern("*/command", "roboreel.Action", "commands sent to the robot"),
    TopicPattern("*/policy_output", "roboreel.PolicyOutput", "what the policy produced"),
    TopicPattern("*/sim_state", "roboreel.SimState", "full simulator state per control step"),
    TopicPattern("*/object_states", "roboreel.ObjectStates", "object poses"),
    TopicPattern("*/task_status", "roboreel.TaskStatus", "goal predicates and success"),
    TopicPattern("*/log", "foxglove.Log", "node log lines"),
    TopicPattern("*/cameras/*/rgb", "foxglove.RawImage", "raw RGB frames (rgb8)"),
    TopicPattern("*/cameras/*/rgb/compressed", "foxglove.CompressedImage", "JPEG/PNG RGB frames"),
    TopicPattern("*/cameras/*/depth", "foxglove.RawImage", "depth in millimetres (16UC1)"),
    TopicPattern("*/cameras/*/segmentation", "foxglove.RawImage", "per-pixel object ids (32SC1)"),
    TopicPattern("*/cameras/*/calibration", "foxglove.CameraCalibration", "intrinsics of the camera"),
    TopicPattern("*/cameras/*/points", "foxglove.PointCloud", "point cloud from depth"),
    TopicPattern("*/cameras/*/tracks", "foxglove.PointCloud", "tracked 2-D/3-D points (video)"),
)


class TopicRegistry:
    """Maps topic patterns to message types; see the module docstring."""

    def __init__(self, patterns: tuple[TopicPattern, ...] = DEFAULT_TOPICS) -> None:
        self._patterns: list[TopicPattern] = list(patterns)
        self._lookup = lru_cache(maxsize=4096)(self._find)

    def register(self, pattern: str, type_name: str, description: str = "") -> None:
        """Add a pattern ahead of the defaults (so it can specialise one of them)."""
        if type_name not in MESSAGE_TYPES:
            raise KeyError(f"unknown message type {type_name!r}; known: {', '.join(sorted(MESSAGE_TYPES))}")
        self._patterns.insert(0, TopicPattern(pattern, type_name, description))
        self._lookup.cache_clear()

    @property
    def patterns(self) -> tuple[TopicPattern, ...]:
        return tuple(self._patterns)

    def _find(self, topic: str) -> TopicPattern | None:
        return next((p for p in self._patterns if topic_matches(p.pattern, topic)), None)

    def lookup(self, topic: str) -> TopicPattern | None:
        """The pattern that governs ``topic``, or None for a topic we do not know."""
        return self._lookup(topic)

    def type_name(self, topic: str) -> str:
        """Full message type name for ``topic``; raises UnknownTopicError if none is registered."""
        found = self._lookup(topic)
        if found is None:
            raise UnknownTopicError(
                f"topic {topic!r} is not in the topic registry; "
                "register it with TopicRegistry.register(pattern, type_name)"
            )
        return found.type_name

    def message_type(self, topic: str) -> MessageType:
        return MESSAGE_TYPES[self.type_name(topic)]

    def check(self, topic: str, type_name: str) -> None:
        """Raise TopicTypeError naming both types when ``type_name`` may not go on ``topic``."""
        expected = self.type_name(topic)
        if expected != type_name:
            raise TopicTypeError(f"topic {topic!r} carries {expected}, not {type_name}")


#: The registry used unless a caller passes its own.
REGISTRY = TopicRegistry()
