"""The actions an episode recorded, for replaying them (``reel record --device replay:EPISODE``)."""

from __future__ import annotations

from pathlib import Path

from google.protobuf.message import Message

from .episode_reader import EpisodeReader


def recorded_actions(path: str | Path, topic: str = "panda/action") -> tuple[list[Message], str]:
    """The ``roboreel.Action`` messages on ``topic`` in log-time order, and the episode's outcome.

    Raises ValueError naming the file when it has none, so a replay fails before a robot moves.
    """
    with EpisodeReader(path) as reader:
        actions = [record.message for record in reader.messages([topic])]
        metadata = reader.metadata
    if not actions:
        raise ValueError(f"{path} has no actions on {topic}; replay needs an episode recorded with actions")
    return actions, metadata.outcome if metadata is not None else "unknown"
