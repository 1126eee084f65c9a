"""Typed messages over Zenoh (DESIGN.md sections 2 and 6).

Every node talks through this module, so every node gets the same guarantees:

* Sessions are loopback only unless a Zenoh config file says otherwise: multicast
  scouting off, listening on ``127.0.0.1`` only. Nodes started as their own processes
  connect to the router ``reel router`` runs on ``tcp/127.0.0.1:7447``; nodes sharing a
  process share one session and need no router. A ``--zenoh-config`` file (Zenoh's own
  JSON5) is passed to Zenoh untouched, so TLS and access control work as Zenoh documents.
* A sample's payload is the serialized protobuf and its encoding
  ``application/protobuf;<full type name>``: any Zenoh client can decode it with the
  descriptors alone. The attachment carries what a recorder needs without decoding:
  publisher id, sequence number and the message's own timestamp (16 + 8 bytes).
* ``SchemaService`` answers ``schemas/<full type name>`` with that type's FileDescriptorSet
  (the bytes MCAP stores as its schema), so a client that knows nothing of roboreel can
  fetch the descriptors over Zenoh too.
* A subscriber never blocks Zenoh's threads: the callback copies the bytes into a bounded
  queue (counting what does not fit) and a thread of its own decodes and delivers them,
  counting decode failures and sequence gaps per topic.
"""

from __future__ import annotations

import collections
import json
import struct
import threading
import time
import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import zenoh
from google.protobuf.message import DecodeError, Message
from mcap_protobuf.schema import build_file_descriptor_set

from .codec import message_time_ns, to_ns
from .messages import MESSAGE_TYPES
from .registry import REGISTRY, TopicRegistry

#: Where ``reel router`` listens and where separately started nodes connect by default.
DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
ENCODING_PREFIX = "application/protobuf;"
#: publisher id (16 bytes, a UUID), sequence number, message timestamp (ns; -1 when it has none)
_ATTACHMENT = struct.Struct("<16sQq")


class TransportError(RuntimeError):
    """A session, publisher or subscriber could not be set up; the message says what to do."""


def encoding_for(type_name: str) -> zenoh.Encoding:
    return zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(type_name)


def type_name_of(encoding: str) -> str | None:
    """The protobuf full name in an ``application/protobuf;<name>`` encoding string, else None."""
    return encoding[len(ENCODING_PREFIX) :] if encoding.startswith(ENCODING_PREFIX) else None


# --- sessions ------------------------------------------------------------------------------------
def session_config(
    *,
    mode: str = "peer",
    connect: Iterable[str] = (),
    listen: Iterable[str] | None = None,
    config_file: str | Path | None = None,
) -> zenoh.Config:
    """A Zenoh config: the file's, untouched, when one is given; otherwise loopback only, no multicast."""
    if config_file is not None:
        path = Path(config_file)
        if not path.is_file():
            raise TransportError(f"Zenoh config {path} does not exist; pass a JSON5 file as Zenoh documents it")
        try:
            return zenoh.Config.from_file(str(path))
        except Exception as exc:  # zenoh raises its own ZError with the parser's message
            raise TransportError(f"Zenoh config {path} is not valid: {exc}") from exc
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    conf.insert_json5("listen/endpoints", json.dumps(list(listen) if listen is not None else ["tcp/127.0.0.1:0"]))
    return conf


def open_session(
    *,
    connect: Iterable[str] = (),
    listen: Iterable[str] | None = None,
    config_file: str | Path | None = None,
    mode: str = "peer",
) -> zenoh.Session:
    """A Zenoh session (see ``session_config``). Close it with ``session.close()``."""
    conf = session_config(mode=mode, connect=connect, listen=listen, config_file=config_file)
    try:
        return zenoh.open(conf)
    except Exception as exc:
        raise TransportError(f"could not open a Zenoh session: {exc}") from exc


def node_session(config_file: str | Path | None = None, router: str = DEFAULT_ROUTER) -> zenoh.Session:
    """The session of a node started as its own process: connected to the local router (``reel router``)."""
    return open_session(connect=[router], config_file=config_file)


def open_router(listen: str = DEFAULT_ROUTER, config_file: str | Path | None = None) -> zenoh.Session:
    """A Zenoh router that relays between nodes started as separate processes."""
    try:
        return open_session(mode="router", listen=[listen], config_file=config_file)
    except TransportError as exc:
        raise TransportError(f"{exc}; is another router already listening on {listen}?") from exc


# --- publishing ----------------------------------------------------------------------------------
class Publisher:
    """Publishes messages of the one type the registry allows on ``topic``."""

    def __init__(
        self,
        session: zenoh.Session,
        topic: str,
        *,
        registry: TopicRegistry = REGISTRY,
        block: bool = False,
        express: bool = False,
    ) -> None:
        self.topic = topic
        self.type_name = registry.type_name(topic)
        self._type = MESSAGE_TYPES[self.type_name]
        self._stamped = message_time_ns(self._type()) is not None  # whether the type has a timestamp field
        self.id = uuid.uuid4().bytes
        self.seq = 0
        congestion = zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
        self._publisher = session.declare_publisher(
            topic, encoding=encoding_for(self.type_name), congestion_control=congestion, express=express
        )

    def put(self, message: Message) -> int:
        """Publish ``message``; returns its sequence number."""
        if type(message) is not self._type and message.DESCRIPTOR.full_name != self.type_name:
            raise TypeError(f"topic {self.topic!r} carries {self.type_name}, not {message.DESCRIPTOR.full_name}")
        stamp = to_ns(message.timestamp) if self._stamped else -1  # type: ignore[attr-defined]
        return self.put_serialized(message.SerializeToString(), stamp)

    def put_serialized(self, payload: bytes, stamp_ns: int) -> int:
        """Publish an already serialized message of this topic's type, whose own timestamp is ``stamp_ns``."""
        seq = self.seq
        self._publisher.put(payload, attachment=_ATTACHMENT.pack(self.id, seq, stamp_ns))
        self.seq += 1
        return seq

    def close(self) -> None:
        self._publisher.undeclare()


class Publishers:
    """One publisher per topic, declared on first use (nodes publish many topics)."""

    def __init__(self, session: zenoh.Session, *, registry: TopicRegistry = REGISTRY, block: bool = False) -> None:
        self._session, self._registry, self._block = session, registry, block
        self._by_topic: dict[str, Publisher] = {}

    def __getitem__(self, topic: str) -> Publisher:
        pub = self._by_topic.get(topic)
        if pub is None:
            pub = self._by_topic[topic] = Publisher(self._session, topic, registry=self._registry, block=self._block)
        return pub

    def put(self, topic: str, message: Message) -> int:
        return self[topic].put(message)

    def close(self) -> None:
        for pub in self._by_topic.values():
            pub.close()
        self._by_topic.clear()


# --- subscribing ---------------------------------------------------------------------------------
@dataclass(slots=True)
class Received:
    """One sample as a subscriber delivers it."""

    topic: str
    type_name: str
    payload: bytes
    recv_ns: int  # wall clock when the sample arrived (the recorder's log_time)
    stamp_ns: int | None  # the message's own timestamp, from the attachment (the MCAP publish_time)
    seq: int | None
    publisher: bytes | None
    message: Message | None = None  # decoded, when the subscriber decodes


@dataclass
class TopicCounts:
    received: int = 0
    dropped: int = 0  # did not fit the queue
    decode_failures: int = 0
    gaps: int = 0  # sequence numbers that never arrived
    publishers: int = 0  # distinct publishers seen (a restarted node is a new one)
    last_seq: dict[bytes, int] = field(default_factory=dict)


#: Seconds the subscriber's thread waits for more samples to gather after handling several at once.
NAP_S = 0.0002


class Subscriber:
    """Subscribes to ``key_expr`` (a topic or a pattern) and delivers samples to ``callback`` on its own thread.

    ``decode=False`` delivers the raw bytes only (a recorder writes them as they came).
    Samples whose type is not the registry's for their topic are counted as decode
    failures and not delivered.
    """

    def __init__(
        self,
        session: zenoh.Session,
        key_expr: str,
        callback: Callable[[Received], None],
        *,
        registry: TopicRegistry = REGISTRY,
        queue_size: int = 4096,
        decode: bool = True,
    ) -> None:
        self.key_expr = key_expr
        self._callback = callback
        self._registry = registry
        self._decode = decode
        # Zenoh's thread appends to a deque and wakes ours only when it sleeps; ours takes whatever has gathered.
        # A queue handing over each sample woke this thread (and passed the GIL back and forth) once per sample.
        # The deque is bounded by counting what went in (only Zenoh's thread writes that count: it delivers one
        # subscriber's samples one at a time) and what came out (only ours writes this one).
        self._items: collections.deque = collections.deque()
        self._wake = threading.Event()
        self._sleeping = False
        self._stopping = False
        self._capacity = queue_size
        self._n_queued = self._n_handled = 0
        self._types: dict[tuple[str, str], str | None] = {}  # (topic, encoding) -> checked type name, or None
        self._lock = threading.Lock()
        self.counts: dict[str, TopicCounts] = {}
        self.errors: list[str] = []  # the first few decode failures, for the status line
        self._thread = threading.Thread(target=self._drain, name=f"sub:{key_expr}", daemon=True)
        self._thread.start()
        self._subscriber = session.declare_subscriber(key_expr, self._on_sample)

    def _count(self, topic: str) -> TopicCounts:
        counts = self.counts.get(topic)
        if counts is None:
            with self._lock:
                counts = self.counts.setdefault(topic, TopicCounts())
        return counts

    def _on_sample(self, sample: zenoh.Sample) -> None:
        """On Zenoh's thread: copy and enqueue, nothing else."""
        attachment = sample.attachment
        item = (
            str(sample.key_expr),
            str(sample.encoding),
            sample.payload.to_bytes(),
            None if attachment is None else attachment.to_bytes(),
            time.time_ns(),
        )
        if self._n_queued - self._n_handled >= self._capacity:
            self._count(item[0]).dropped += 1
            return
        self._n_queued += 1
        self._items.append(item)
        if self._sleeping:
            self._wake.set()

    def _drain(self) -> None:
        items = self._items
        while True:
            batch = 0
            while items:
                item = items.popleft()
                try:
                    received = self._receive(*item)
                    if received is not None:
                        self._callback(received)
                finally:
                    self._n_handled += 1
                batch += 1
            if self._stopping:
                return
            if batch > 1:  # a busy stream: let the next samples gather for a moment rather than wake per sample
                time.sleep(NAP_S)
                continue
            self._sleeping = True
            if not items and not self._stopping:  # checked after raising the flag: no wake-up can be missed
                self._wake.wait()
            self._sleeping = False
            self._wake.clear()

    def _type_of(self, topic: str, encoding: str) -> str | None:
        """The type a sample of ``topic`` with ``encoding`` is decoded as, None if it may not be (cached: this is
        the same answer for every sample of a stream)."""
        key = (topic, encoding)
        if key not in self._types:
            type_name = type_name_of(encoding)
            expected = self._registry.lookup(topic)
            known = type_name is not None and type_name in MESSAGE_TYPES
            self._types[key] = type_name if known and (not expected or expected.type_name == type_name) else None
        return self._types[key]

    def _receive(
        self, topic: str, encoding: str, payload: bytes, attachment: bytes | None, recv_ns: int
    ) -> Received | None:
        counts = self._count(topic)
        type_name = self._type_of(topic, encoding)
        if type_name is None:
            expected = self._registry.lookup(topic)
            why = f"{topic}: encoding {encoding!r}" + (f", the registry says {expected.type_name}" if expected else "")
            return self._failed(counts, why)
        publisher = seq = stamp = None
        if attachment is not None and len(attachment) == _ATTACHMENT.size:
            publisher, seq, stamp = _ATTACHMENT.unpack(attachment)
            stamp = None if stamp < 0 else stamp
            self._track(counts, publisher, seq)
        counts.received += 1
        received = Received(topic, type_name, payload, recv_ns, stamp, seq, publisher)
        if self._decode:
            try:
                received.message = MESSAGE_TYPES[type_name].FromString(payload)
            except DecodeError as exc:
                return self._failed(counts, f"{topic}: {type_name} does not decode ({exc})")
        return received

    def _failed(self, counts: TopicCounts, why: str) -> None:
        counts.decode_failures += 1
        if len(self.errors) < 10:
            self.errors.append(why)
        return None

    @staticmethod
    def _track(counts: TopicCounts, publisher: bytes, seq: int) -> None:
        last = counts.last_seq.get(publisher)
        if last is None:
            counts.publishers += 1
        elif seq > last + 1:
            counts.gaps += seq - last - 1
        counts.last_seq[publisher] = seq

    def pending(self) -> int:
        return self._n_queued - self._n_handled

    def drain(self, timeout: float = 5.0) -> bool:
        """Wait until every queued sample has been delivered; False on timeout."""
        deadline = time.monotonic() + timeout
        while self.pending():
            if time.monotonic() > deadline:
                return False
            time.sleep(0.002)
        return True

    def close(self) -> None:
        self._subscriber.undeclare()
        self._stopping = True
        self._wake.set()
        self._thread.join(timeout=5.0)


# --- services ------------------------------------------------------------------------------------
class Service:
    """A Zenoh queryable answering requests on ``key`` (e.g. ``panda/service/reset``) with ``handler``'s bytes.

    The handler runs on Zenoh's thread and must be quick, or hand the work to the node's own
    loop; an exception becomes an error reply carrying its message.
    """

    def __init__(self, session: zenoh.Session, key: str, handler: Callable[[bytes], bytes]) -> None:
        self.key = key
        self._handler = handler
        self._queryable = session.declare_queryable(key, self._on_query)

    def _on_query(self, query: zenoh.Query) -> None:
        payload = b"" if query.payload is None else query.payload.to_bytes()
        try:
            query.reply(self.key, self._handler(payload))
        except Exception as exc:  # the caller gets the reason instead of a timeout
            query.reply_err(f"{type(exc).__name__}: {exc}")

    def close(self) -> None:
        self._queryable.undeclare()


def call(session: zenoh.Session, key: str, payload: bytes = b"", timeout: float = 10.0) -> bytes:
    """Send one request to the service on ``key`` and return its reply; raises TransportError on error or silence.

    A node that has just connected may not have heard of the service yet (declarations take
    a moment to propagate), so the request waits until a matching service is known; it is
    sent once (a repeated reset would reset twice) and may take the rest of ``timeout``.
    """
    deadline = time.monotonic() + timeout
    querier = session.declare_querier(key, timeout=timeout)
    try:
        while not querier.matching_status.matching:
            if time.monotonic() > deadline:
                raise TransportError(f"no answer from {key} within {timeout:.0f} s; is the node running and connected?")
            time.sleep(0.02)
        for reply in querier.get(payload=payload):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
            raise TransportError(f"{key}: {reply.err.payload.to_bytes().decode(errors='replace')}")
    finally:
        querier.undeclare()
    raise TransportError(f"no answer from {key} within {timeout:.0f} s; is the node running and connected?")


SCHEMA_PREFIX = "schemas"


class SchemaService:
    """Answers ``schemas/<full type name>`` with the serialized FileDescriptorSet of every type we publish."""

    def __init__(self, session: zenoh.Session) -> None:
        self._sets = {name: build_file_descriptor_set(cls).SerializeToString() for name, cls in MESSAGE_TYPES.items()}
        self._queryable = session.declare_queryable(f"{SCHEMA_PREFIX}/**", self._on_query)

    def _on_query(self, query: zenoh.Query) -> None:
        key = str(query.key_expr)
        name = key[len(SCHEMA_PREFIX) + 1 :]
        data = self._sets.get(name)
        if data is None:
            query.reply_err(f"no schema {name!r}; known: {', '.join(sorted(self._sets))}")
        else:
            query.reply(key, data)

    def close(self) -> None:
        self._queryable.undeclare()
