"""Republish an episode over Zenoh with its recorded timing, so any node consumes a log as if it were live.

Messages go out in log-time order (when the recorder received them), spaced as they
were received, divided by ``speed``; ``as_fast_as_possible`` drops the spacing and
blocks instead of dropping when Zenoh's queues are full, so a recorder on the other
end receives every message. Each sample carries the bytes that were recorded and the
message's own timestamp (the recorded ``publish_time``), through the same typed
publishers every node uses, so a subscriber cannot tell a replay from the robot.
The episode's own bookkeeping (``episode/*``, ``recorder/*``) is not republished: a
recorder listening writes its own. A set ``stop`` (SIGTERM and the like) ends the replay after the
message being published.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from ..schemas.errors import RoboreelError
from ..schemas.messages import MESSAGE_TYPES
from ..schemas.registry import TopicRegistry, topic_matches
from ..schemas.transport import Publisher
from .episode_reader import EpisodeReader

#: Topics that describe the recording rather than what was recorded.
BOOKKEEPING = ("episode/**", "recorder/**")
#: How long a replay waits for a first subscriber before it plays to no one, and how much longer it waits once one
#: matched for the other topics' subscribers (a router sends a joining session its subscriptions together).
FIRST_LISTENER_S, OTHER_LISTENERS_S = 1.0, 0.05


class ReplayError(RoboreelError, ValueError):
    """Replay options or an episode that give nothing to play; the message names the option or file."""


@dataclass(frozen=True)
class ReplayOptions:
    speed: float = 1.0
    as_fast_as_possible: bool = False
    topics: Sequence[str] = ()  # key-expression patterns; empty: every data topic
    prefix: str = ""  # published as ``<prefix>/<topic>``
    start_s: float | None = None  # seconds from the first message of the replayed topics
    end_s: float | None = None

    def __post_init__(self) -> None:  # checked when the options are made, before any session is opened
        if self.speed <= 0:
            raise ReplayError(f"--speed must be positive, got {self.speed:g}; 1 plays at the recorded pace")


@dataclass
class ReplayStats:
    published: dict[str, int] = field(default_factory=dict)  # per recorded topic
    skipped: dict[str, str] = field(default_factory=dict)  # topic -> why it was not replayed
    seconds: float = 0.0
    late_ns: int = 0  # how far behind its schedule the worst message went out

    @property
    def total(self) -> int:
        return sum(self.published.values())


class Replayer:
    """Plays one episode file into a Zenoh session; see the module docstring."""

    def __init__(self, session: zenoh.Session, path: str | Path, options: ReplayOptions = ReplayOptions()) -> None:
        self.path = Path(path)
        self.options = options
        self._session = session
        self.stats = ReplayStats()
        self._prefix = options.prefix.strip("/")
        self._reader = EpisodeReader(self.path)
        self._topics = self._choose_topics()

    def _choose_topics(self) -> dict[str, str]:
        """Recorded topic -> type name of what will be replayed; the rest goes to ``stats.skipped`` with why.
        Also finds where the replayed topics begin, which ``--from``/``--to`` count from."""
        chosen = {}
        self._first = None
        for info in self._reader.topics():
            topic = info.topic
            if any(topic_matches(p, topic) for p in BOOKKEEPING):
                continue
            if self.options.topics and not any(topic_matches(p, topic) for p in self.options.topics):
                continue
            if info.type_name not in MESSAGE_TYPES:
                self.stats.skipped[topic] = f"type {info.type_name or info.message_encoding!r} is not one of ours"
                continue
            chosen[topic] = info.type_name
            self._first = info.start_ns if self._first is None else min(self._first, info.start_ns)
        if not chosen:
            wanted = ", ".join(self.options.topics) or "any data topic"
            raise ReplayError(f"{self.path}: nothing to replay ({wanted} matches no replayable topic)")
        return chosen

    def out_topic(self, topic: str) -> str:
        return f"{self._prefix}/{topic}" if self._prefix else topic

    def _window(self) -> tuple[int | None, int | None]:
        start = None if self.options.start_s is None else self._first + int(self.options.start_s * 1e9)
        end = None if self.options.end_s is None else self._first + int(self.options.end_s * 1e9)
        return start, end

    def run(self, on_message: Callable[[int], None] | None = None, stop: threading.Event | None = None) -> ReplayStats:
        """Play the episode once, or until ``stop`` is set; ``on_message(n)`` after every message (progress)."""
        registry = TopicRegistry(())
        for topic, type_name in self._topics.items():
            registry.register(self.out_topic(topic), type_name)
        publishers = {
            topic: Publisher(self._session, self.out_topic(topic), registry=registry,
                             block=self.options.as_fast_as_possible)
            for topic in self._topics
        }  # fmt: skip
        stop = stop or threading.Event()
        try:
            self._await_listeners(publishers.values(), stop)
            began = time.monotonic()
            self._play(publishers, on_message, stop)
        finally:
            for publisher in publishers.values():
                publisher.close()
        self.stats.seconds = time.monotonic() - began  # playing, not waiting for subscribers
        return self.stats

    @staticmethod
    def _await_listeners(publishers: Iterable[Publisher], stop: threading.Event) -> None:
        """Waits until the session knows each topic's subscribers: a session that has just joined learns them a
        millisecond or two later, and a put before then is dropped on this side (a recorder lost its first messages).
        """
        waiting = list(publishers)
        deadline = time.monotonic() + FIRST_LISTENER_S
        while waiting and time.monotonic() < deadline and not stop.is_set():
            unheard = [p for p in waiting if not p.heard]
            if len(unheard) < len(waiting):  # a subscriber matched: the others' declarations came with it
                deadline = min(deadline, time.monotonic() + OTHER_LISTENERS_S)
            waiting = unheard
            stop.wait(0.001)

    def _play(
        self, publishers: dict[str, Publisher], on_message: Callable[[int], None] | None, stop: threading.Event
    ) -> None:
        start, end = self._window()
        paced = not self.options.as_fast_as_possible
        origin = wall = None
        published = self.stats.published
        for raw in self._reader.iter_raw(list(self._topics), start, end):
            if stop.is_set():
                return
            if origin is None:
                origin, wall = raw.log_time, time.monotonic_ns()
            if paced:
                due = wall + int((raw.log_time - origin) / self.options.speed)
                wait = due - time.monotonic_ns()
                if wait <= 0:
                    self.stats.late_ns = max(self.stats.late_ns, -wait)
                elif stop.wait(wait / 1e9):
                    return
            publishers[raw.topic].put_serialized(raw.data, raw.publish_time)
            published[raw.topic] = published.get(raw.topic, 0) + 1
            if on_message is not None:
                on_message(1)

    def message_count(self) -> int | None:
        """Messages a replay publishes, for a progress bar; None for a time window (counting it would read the
        window twice)."""
        if self.options.start_s is not None or self.options.end_s is not None:
            return None
        return sum(i.count for i in self._reader.topics() if i.topic in self._topics)

    def close(self) -> None:
        self._reader.close()

    def __enter__(self) -> Replayer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
