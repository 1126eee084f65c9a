"""The actions an episode recorded: for replaying them (``reel record --device replay:EPISODE``), and how late
the robot applied them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from google.protobuf.message import Message

from ..schemas.codec import to_ns
from ..schemas.episode_meta import EpisodeMetadata
from .episode_reader import EpisodeReader, MissingTopicError


def recorded_actions(path: str | Path, topic: str = "panda/action") -> tuple[list[Message], str]:
    """The ``roboreel.Action`` messages on ``topic`` in log-time order, and the episode's outcome.

    Raises MissingTopicError naming the file when it has none, so a replay fails before a robot moves.
    """
    actions, metadata = _actions(path, topic)
    if not actions:
        raise MissingTopicError(f"{path} has no actions on {topic}; replay needs an episode recorded with actions")
    return actions, metadata.outcome if metadata is not None else "unknown"


def late_actions(path: str | Path, topic: str = "panda/action") -> tuple[int, int]:
    """How many of the episode's actions the robot applied half a control period or more after the observation
    they answer, and how many actions there are.

    A late action means the robot stepped on with its previous command before this one arrived: the
    operator (or expert) acted on a state one step old, and a learner sees the effect of that lag in
    the demonstration but not in a closed-loop rollout. The control period is the actions' median spacing.
    """
    actions, _ = _actions(path, topic)
    if len(actions) < 2:
        return 0, len(actions)
    applied = np.array([to_ns(a.timestamp) for a in actions], dtype=np.int64)
    answered = np.array([to_ns(a.obs_stamp) for a in actions], dtype=np.int64)
    period = float(np.median(np.diff(applied)))
    return int(np.count_nonzero(applied - answered >= period / 2)), len(actions)


def _actions(path: str | Path, topic: str) -> tuple[list[Message], EpisodeMetadata | None]:
    """The ``roboreel.Action`` messages on ``topic`` in log-time order, and the episode's metadata."""
    with EpisodeReader(path) as reader:
        return [record.message for record in reader.messages([topic])], reader.metadata
