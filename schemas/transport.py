"""Typed messages over Zenoh (ARCHITECTURE.md sections 2 and 6).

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
* A subscriber never blocks Zenoh's threads: samples wait in a bounded Zenoh ring channel
  (filled without Python's GIL) and a thread of its own decodes and delivers them,
  counting drops, decode failures and sequence gaps per topic. A node that must account
  for every sample (the robot, for its commands) also hears of each one it could not
  deliver, and why: ``on_undelivered``.
* A wait for a peer (``AwakeTimer``) counts only the time this process runs, so a process stopped
  and continued (SIGSTOP, a suspended machine) does not take its own pause for the peer's silence.
"""

from __future__ import annotations

import atexit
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

from .codec import message_time_ns
from .errors import RoboreelError
from .messages import MESSAGE_TYPES
from .registry import REGISTRY, TopicRegistry, TopicTypeError

#: Where ``reel router`` listens and where separately started nodes connect by default.
DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
#: Seconds a node started as its own process keeps trying to reach the router before it gives up: long enough
#: for a router started in the same breath (``reel router & reel robot``), short enough that a missing one is
#: an error, not a hang.
ROUTER_WAIT_S = 10.0
ENCODING_PREFIX = "application/protobuf;"
#: publisher id (16 bytes, a UUID), sequence number, message timestamp (ns; -1 when it has none)
_ATTACHMENT = struct.Struct("<16sQq")


#: Why a subscriber could not deliver a sample typed (``Undelivered.cause``).
WRONG_ENCODING = "wrong encoding"  # not ``application/protobuf;<full type name>`` (none, text, bare protobuf)
WRONG_TYPE = "wrong type"  # a protobuf, but not of the type the registry says the topic carries
UNDECODABLE = "undecodable"  # the payload does not parse as the type its encoding names


class TransportError(RoboreelError, RuntimeError):
    """A session, publisher or subscriber could not be set up; the message says what to do."""


def encoding_for(type_name: str) -> zenoh.Encoding:
    return zenoh.Encoding.APPLICATION_PROTOBUF.with_schema(type_name)


def type_name_of(encoding: str) -> str | None:
    """The protobuf full name in an ``application/protobuf;<name>`` encoding string, else None."""
    return encoding[len(ENCODING_PREFIX) :] if encoding.startswith(ENCODING_PREFIX) else None


# --- sessions ------------------------------------------------------------------------------------
#: Batches of 64 KiB a Zenoh link queues per priority before a publisher that does not block drops (Zenoh's most).
TX_QUEUE_BATCHES = 16


def session_config(
    *,
    mode: str = "peer",
    connect: Iterable[str] = (),
    listen: Iterable[str] | None = None,
    config_file: str | Path | None = None,
    connect_timeout: float | None = None,
) -> zenoh.Config:
    """A Zenoh config: the file's, untouched, when one is given; otherwise loopback only, no multicast.

    With ``connect_timeout`` (s), opening fails unless a ``connect`` endpoint answers within it; without, the
    session opens at once and keeps trying to connect in the background.
    """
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
    # Zenoh's shared-memory transport maps each publishing process's 16 MiB pool into every receiver on the host
    # and keeps it mapped and locked after the publisher exits (eclipse-zenoh/zenoh#2787): each robot node restart
    # would cost every recorder, viewer and router 17 MiB for good, and fill a container's /dev/shm. Samples here
    # are small (a camera frame is a JPEG of a few KiB), so loopback TCP costs nothing that matters.
    conf.insert_json5("transport/shared_memory/enabled", "false")
    # So each control step's burst (two 128 px cameras: about 80 KiB, depth included) waits in the transmit queue,
    # not dropped, when the sending process is short of CPU: Zenoh's default of 2 batches of 64 KiB dropped 1 in 4
    # samples of a step's tail in a niced publisher; 16 dropped none (batches are allocated as they are needed).
    conf.insert_json5("transport/link/tx/queue/size/data", str(TX_QUEUE_BATCHES))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    conf.insert_json5("listen/endpoints", json.dumps(list(listen) if listen is not None else ["tcp/127.0.0.1:0"]))
    if connect_timeout is not None:
        conf.insert_json5("connect/timeout_ms", str(int(connect_timeout * 1000)))
        conf.insert_json5("connect/exit_on_failure", "true")
    return conf


def open_session(
    *,
    connect: Iterable[str] = (),
    listen: Iterable[str] | None = None,
    config_file: str | Path | None = None,
    mode: str = "peer",
    connect_timeout: float | None = None,
) -> zenoh.Session:
    """A Zenoh session (see ``session_config``). Close it with ``session.close()``."""
    conf = session_config(
        mode=mode, connect=connect, listen=listen, config_file=config_file, connect_timeout=connect_timeout
    )
    try:
        return zenoh.open(conf)
    except Exception as exc:
        raise TransportError(f"could not open a Zenoh session: {exc}") from exc


def node_session(config_file: str | Path | None = None, router: str = DEFAULT_ROUTER) -> zenoh.Session:
    """The session of a node started as its own process: connected to the local router (``reel router``).

    Without a config file the router must answer within ``ROUTER_WAIT_S``: a node with nobody to talk to would
    otherwise wait on its first request for minutes.
    """
    try:
        return open_session(connect=[router], config_file=config_file, connect_timeout=ROUTER_WAIT_S)
    except TransportError as exc:
        if config_file is not None:
            raise
        raise TransportError(
            f"no Zenoh router answers at {router} (waited {ROUTER_WAIT_S:.0f} s): start one with `reel router` "
            "or point --router at the one you run"
        ) from exc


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
        self.id = uuid.uuid4().bytes
        self.seq = 0
        congestion = zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
        self._publisher = session.declare_publisher(
            topic, encoding=encoding_for(self.type_name), congestion_control=congestion, express=express
        )

    def put(self, message: Message) -> int:
        """Publish ``message``; returns its sequence number."""
        if type(message) is not self._type and message.DESCRIPTOR.full_name != self.type_name:
            raise TopicTypeError(f"topic {self.topic!r} carries {self.type_name}, not {message.DESCRIPTOR.full_name}")
        stamp = message_time_ns(message)
        return self.put_serialized(message.SerializeToString(), -1 if stamp is None else stamp)

    def put_serialized(self, payload: bytes, stamp_ns: int) -> int:
        """Publish an already serialized message of this topic's type, whose own timestamp is ``stamp_ns``."""
        seq = self.seq
        self._publisher.put(payload, attachment=_ATTACHMENT.pack(self.id, seq, stamp_ns))
        self.seq += 1
        return seq

    @property
    def heard(self) -> bool:
        """Whether a subscriber this session knows of matches the topic (a put before then reaches no one)."""
        return self._publisher.matching_status.matching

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


@dataclass(frozen=True, slots=True)
class Undelivered:
    """A sample a subscriber did not deliver: ``cause`` is WRONG_ENCODING, WRONG_TYPE or UNDECODABLE."""

    topic: str
    cause: str
    why: str


@dataclass
class TopicCounts:
    received: int = 0
    dropped: int = 0  # discarded by this subscriber's queue, full because its consumer fell behind
    decode_failures: int = 0
    gaps: int = 0  # sequence numbers that never arrived: lost between the publisher and this subscriber
    publishers: int = 0  # distinct publishers seen (a restarted node is a new one)
    last_seq: dict[bytes, int] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class _Stream:
    """One topic's samples with one encoding: where they are counted and how they decode (None: they may not)."""

    counts: TopicCounts
    type_name: str | None
    decode: Callable[[bytes], Message] | None
    cause: str = ""
    why: str = ""


class Subscriber:
    """Subscribes to ``key_expr`` (a topic or a pattern) and delivers samples to ``callback`` on its own thread.

    ``decode=False`` delivers the raw bytes only (a recorder writes them as they came).
    Samples whose type is not the registry's for their topic are counted as decode
    failures and not delivered; ``on_undelivered`` hears of each such sample, and why.

    Samples wait in a Zenoh ring channel of ``queue_size`` samples, which Zenoh fills
    without taking Python's GIL: a Python callback on Zenoh's thread took the GIL once per
    sample, and handing the samples over to a thread of ours took it again, which cost
    more than everything else a typed subscriber does. When the ring is full, Zenoh
    discards its oldest sample and never waits. That shows here as missing sequence
    numbers, counted as ``dropped`` when they appear in a stretch of at least
    ``queue_size`` samples taken without the ring running empty (only such a stretch can
    have overflowed it: after its last overflow a full ring's samples are all still to be
    taken), and otherwise as ``gaps``. What the ring discards cannot be counted when it
    comes from a client that sends no attachment (no sequence numbers) or from a publisher
    not heard from before.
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
        on_undelivered: Callable[[Undelivered], None] | None = None,
    ) -> None:
        self.key_expr = key_expr
        self._callback = callback
        self._on_undelivered = on_undelivered
        self._registry = registry
        self._decode = decode
        self._capacity = queue_size
        self._taken = 0  # samples taken from the ring so far
        self._run = 0  # samples taken since the ring was last found empty
        self._unsure: list[tuple[TopicCounts, int]] = []  # gaps of this run, while it is too short to tell
        self._idle = False  # the thread waits on an empty ring
        self._streams: dict[tuple[str, str | bytes], _Stream] = {}  # by (topic, encoding) and (topic, publisher)
        self._lock = threading.Lock()
        self.counts: dict[str, TopicCounts] = {}
        self.errors: list[str] = []  # the first few decode failures, for the status line
        self._subscriber = session.declare_subscriber(key_expr, zenoh.handlers.RingChannel(queue_size))
        self._thread = threading.Thread(
            target=self._take, args=(self._subscriber.handler,), name=f"sub:{key_expr}", daemon=True
        )
        self._thread.start()
        _OPEN_SUBSCRIBERS.add(self)

    def _count(self, topic: str) -> TopicCounts:
        counts = self.counts.get(topic)
        if counts is None:
            with self._lock:
                counts = self.counts.setdefault(topic, TopicCounts())
        return counts

    def _take(self, ring: zenoh.handlers.Handler) -> None:
        """On our thread: take each sample from the ring, decode and deliver it; return when the ring is closed."""
        try_recv, recv = ring.try_recv, ring.recv
        topic = None if any(c in self.key_expr for c in "*$") else self.key_expr  # one topic: no need to ask
        while True:
            try:
                sample = try_recv()
                if sample is None:
                    self._ran_empty()
                    self._idle = True
                    sample = recv()
            except zenoh.ZError:  # undeclared, and every sample taken
                return
            finally:
                self._idle = False
            self._taken += 1
            self._run += 1
            if self._run == self._capacity:
                self._settle_gaps(dropped=True)
            attachment = sample.attachment
            received = self._receive(
                topic or str(sample.key_expr),
                sample,
                None if attachment is None else attachment.to_bytes(),
                time.time_ns(),
            )
            if received is not None:
                self._callback(received)

    def _ran_empty(self) -> None:
        """The ring is empty: the run that ended could not have overflowed it if it was shorter than the ring."""
        if self._unsure:
            self._settle_gaps(dropped=False)
        self._run = 0

    def _settle_gaps(self, *, dropped: bool) -> None:
        for counts, n in self._unsure:
            if dropped:
                counts.dropped += n
            else:
                counts.gaps += n
        self._unsure.clear()

    def _stream(self, topic: str, encoding: str) -> _Stream:
        """What every sample of ``topic`` with ``encoding`` shares: its counts and how it decodes (cached)."""
        key = (topic, encoding)
        stream = self._streams.get(key)
        if stream is None:
            type_name = type_name_of(encoding)
            expected = self._registry.lookup(topic)
            known = type_name is not None and type_name in MESSAGE_TYPES
            if known and (not expected or expected.type_name == type_name):
                stream = _Stream(self._count(topic), type_name, MESSAGE_TYPES[type_name].FromString)
            else:
                why = f"{topic}: encoding {encoding!r}"
                if expected:
                    why += f", the registry says {expected.type_name}"
                cause = WRONG_ENCODING if type_name is None else WRONG_TYPE
                stream = _Stream(self._count(topic), None, None, cause, why)
            self._streams[key] = stream
        return stream

    def _receive(self, topic: str, sample: zenoh.Sample, attachment: bytes | None, recv_ns: int) -> Received | None:
        publisher = seq = stamp = None
        if attachment is not None and len(attachment) == _ATTACHMENT.size:
            publisher, seq, stamp = _ATTACHMENT.unpack(attachment)
            stamp = None if stamp < 0 else stamp
        # A roboreel publisher declares its encoding once, so its samples share its first sample's check.
        stream = self._streams.get((topic, publisher)) if publisher else None
        if stream is None:
            encoding = str(sample.encoding)
            stream = self._streams.get((topic, encoding)) or self._stream(topic, encoding)
            if publisher:
                self._streams[(topic, publisher)] = stream
        counts, type_name = stream.counts, stream.type_name
        if type_name is None:
            return self._failed(topic, counts, stream.cause, stream.why)
        if publisher:
            self._track(counts, publisher, seq)
        counts.received += 1
        payload = sample.payload.to_bytes()
        received = Received(topic, type_name, payload, recv_ns, stamp, seq, publisher)
        if self._decode:
            try:
                received.message = stream.decode(payload)
            except DecodeError as exc:
                return self._failed(topic, counts, UNDECODABLE, f"{topic}: {type_name} does not decode ({exc})")
        return received

    def _failed(self, topic: str, counts: TopicCounts, cause: str, why: str) -> None:
        counts.decode_failures += 1
        if len(self.errors) < 10:
            self.errors.append(why)
        if self._on_undelivered is not None:
            self._on_undelivered(Undelivered(topic, cause, why))
        return None

    def _track(self, counts: TopicCounts, publisher: bytes, seq: int) -> None:
        last = counts.last_seq.get(publisher)
        if last is None:
            counts.publishers += 1
        elif seq > last + 1:
            if self._run >= self._capacity:
                counts.dropped += seq - last - 1
            else:
                self._unsure.append((counts, seq - last - 1))
        counts.last_seq[publisher] = seq

    def drain(self, timeout: float = 5.0) -> bool:
        """Wait until every sample that has arrived has been delivered; False on timeout."""
        deadline = time.monotonic() + timeout
        while True:
            taken = self._taken
            if self._idle:
                time.sleep(0.001)  # a sample that arrived just before may still be waking the thread
                if self._idle and self._taken == taken:
                    return True
            elif time.monotonic() > deadline:
                return False
            else:
                time.sleep(0.001)

    def close(self) -> None:
        """Stop: the thread delivers what the ring still holds, then ends."""
        if self in _OPEN_SUBSCRIBERS:
            _OPEN_SUBSCRIBERS.discard(self)
            self._subscriber.undeclare()
        self._thread.join(timeout=5.0)


_OPEN_SUBSCRIBERS: set[Subscriber] = set()


@atexit.register
def _close_subscribers() -> None:
    """Close what is still open while the interpreter can still run our threads: once it is finalizing, Zenoh
    closes the rings, and a thread woken from its wait then can only abort the process."""
    for sub in list(_OPEN_SUBSCRIBERS):
        sub.close()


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


#: The longest gap between two looks of an ``AwakeTimer`` that counts in full: a longer one is this process stopped.
AWAKE_GAP = 1.0


class AwakeTimer:
    """A peer's silence, counted only while this process runs, looked at every ``look`` seconds. A gap between two
    looks longer than ``AWAKE_GAP`` is the process stopped (SIGSTOP, a suspended laptop, a starved machine), not the
    peer silent, and counts as one look: a peer in this process stopped with it, and one elsewhere has been heard
    since. A plain deadline made a node stopped for a while give up on its peer the moment it went on."""

    def __init__(self, seconds: float, look: float) -> None:
        self.left, self.look, self._last = seconds, look, time.monotonic()

    def remaining(self) -> float:
        """The silence still to be waited for (<= 0: the peer is silent); the time until the next look is at most
        ``min(remaining, look)``."""
        now = time.monotonic()
        gap, self._last = now - self._last, now
        self.left -= gap if gap <= AWAKE_GAP else self.look
        return self.left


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
