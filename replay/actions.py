"""The actions an episode recorded: for replaying them (``reel record --device replay:EPISODE``), how late the
robot applied them, the lock-steps it missed, and what became of the commands it received."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from google.protobuf.message import Message

from ..schemas.codec import to_ns
from ..schemas.command import COMMAND_COUNTS, MISSED_STEP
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


def missed_steps(path: str | Path, robot: str = "panda") -> int:
    """How many control steps the robot took in lock-step without an answer to its observation (it held its
    targets after the timeout and wrote a ``<robot>/log`` line named ``lockstep/missed``)."""
    topic = f"{robot}/log"
    with EpisodeReader(path) as reader:
        if topic not in {t.topic for t in reader.topics()}:
            return 0
        return sum(record.message.name == MISSED_STEP for record in reader.messages([topic]))


def _actions(path: str | Path, topic: str) -> tuple[list[Message], EpisodeMetadata | None]:
    """The ``roboreel.Action`` messages on ``topic`` in log-time order (none when the episode has no such topic: an
    expert that gave up before its first step recorded none), and the episode's metadata."""
    with EpisodeReader(path) as reader:
        if topic not in {t.topic for t in reader.topics()}:
            return [], reader.metadata
        return [record.message for record in reader.messages([topic])], reader.metadata


def command_counts(path: str | Path, robot: str = "panda") -> dict[str, int]:
    """What became of the commands the robot received during the episode (control/robot_node.py,
    ``COMMAND_OUTCOMES``): its ``command/counts`` log lines, plus as applied the actions it recorded that no line
    counts as clamped or unstamped. Only outcomes that happened appear."""
    counts: dict[str, int] = {}
    log, action = f"{robot}/log", f"{robot}/action"
    with EpisodeReader(path) as reader:
        present = {t.topic: t.count for t in reader.topics()}
        if log in present:
            for record in reader.messages([log]):
                if record.message.name == COMMAND_COUNTS:
                    for outcome, n in json.loads(record.message.message)["counts"].items():
                        counts[outcome] = counts.get(outcome, 0) + int(n)
    applied = present.get(action, 0) - counts.get("clamped", 0) - counts.get("unstamped", 0)
    return {"applied": applied, **counts} if applied else counts
