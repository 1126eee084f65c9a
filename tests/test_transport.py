"""Typed Zenoh transport on real loopback sessions: types, sequence numbers, drops, decode failures, services."""

from __future__ import annotations

import itertools
import json
import threading
import time

import pytest
import zenoh
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from roboreel.schemas import codec
from roboreel.schemas.messages import MESSAGE_TYPES
from roboreel.schemas.registry import UnknownTopicError
from roboreel.schemas.transport import (
    Publisher,
    SchemaService,
    Service,
    Subscriber,
    TransportError,
    call,
    encoding_for,
    open_session,
    session_config,
)

JointStates = MESSAGE_TYPES["foxglove.JointStates"]
_PORTS = itertools.count(17500)


@pytest.fixture
def pair():
    """Two peer sessions on loopback, the second connected to the first."""
    port = next(_PORTS)
    a = open_session(listen=[f"tcp/127.0.0.1:{port}"])
    b = open_session(connect=[f"tcp/127.0.0.1:{port}"])
    time.sleep(0.3)
    yield a, b
    b.close()
    a.close()


def _joints(stamp: int) -> JointStates:
    msg = JointStates()
    codec.set_ns(msg.timestamp, stamp)
    msg.joints.add(name="panda_joint1", position=stamp * 1e-3)
    return msg


def _wait_for(predicate, timeout: float = 5.0, message=lambda: "") -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out {message()}"
        time.sleep(0.01)


def test_typed_round_trip_carries_sequence_and_timestamp(pair):
    a, b = pair
    got = []
    sub = Subscriber(b, "panda/**", got.append)
    time.sleep(0.3)
    pub = Publisher(a, "panda/joint_states")
    for i in range(50):
        pub.put(_joints(1_000 + i))
    _wait_for(lambda: len(got) == 50)
    sub.close()
    assert [r.seq for r in got] == list(range(50))
    assert [r.stamp_ns for r in got] == [1_000 + i for i in range(50)]
    assert got[7].message == _joints(1_007)
    assert got[0].type_name == "foxglove.JointStates"
    assert sub.counts["panda/joint_states"].received == 50
    assert sub.counts["panda/joint_states"].gaps == 0


def test_publisher_refuses_the_wrong_type_and_unknown_topics(pair):
    a, _ = pair
    pub = Publisher(a, "panda/joint_states")
    with pytest.raises(TypeError, match=r"carries foxglove\.JointStates, not roboreel\.Action"):
        pub.put(MESSAGE_TYPES["roboreel.Action"]())
    with pytest.raises(UnknownTopicError, match="not in the topic registry"):
        Publisher(a, "nobody/knows/this")


def test_bad_samples_are_counted_not_delivered(pair):
    a, b = pair
    got = []
    sub = Subscriber(b, "panda/**", got.append)
    time.sleep(0.3)
    raw = a.declare_publisher("panda/joint_states", encoding=encoding_for("foxglove.JointStates"))
    raw.put(b"\xff\xff\xff garbage")  # right encoding, not a JointStates
    wrong = a.declare_publisher("panda/joint_states", encoding=encoding_for("roboreel.Action"))
    wrong.put(MESSAGE_TYPES["roboreel.Action"]().SerializeToString())  # the registry says JointStates
    Publisher(a, "panda/joint_states").put(_joints(5))
    _wait_for(lambda: len(got) == 1 and sub.counts["panda/joint_states"].decode_failures == 2)
    sub.close()
    assert got[0].message == _joints(5)
    assert any("does not decode" in e for e in sub.errors)
    assert any("the registry says foxglove.JointStates" in e for e in sub.errors)


def test_a_slow_consumer_drops_and_counts_without_blocking_zenoh(pair):
    a, b = pair
    release = threading.Event()
    got = []
    sub = Subscriber(b, "panda/joint_states", lambda r: (release.wait(), got.append(r)), queue_size=8)
    time.sleep(0.3)
    pub = Publisher(a, "panda/joint_states", block=True)
    pub.put(_joints(0))
    _wait_for(lambda: "panda/joint_states" in sub.counts)  # the callback is stuck on it
    counts = sub.counts["panda/joint_states"]
    started = time.monotonic()
    for i in range(1, 200):
        pub.put(_joints(i))
    publish_seconds = time.monotonic() - started
    release.set()
    _wait_for(lambda: counts.received + counts.dropped == 200, message=lambda: counts)
    assert sub.drain()
    sub.close()
    assert counts.dropped > 150  # the queue holds 8; the callback was stuck
    assert counts.gaps == 0  # nothing was lost on the way: the queue discarded them
    assert publish_seconds < 2.0  # Zenoh's threads never waited for the consumer


def test_sequence_gaps_and_restarted_publishers_are_counted(pair):
    a, b = pair
    got = []
    sub = Subscriber(b, "panda/joint_states", got.append)
    time.sleep(0.3)
    pub = Publisher(a, "panda/joint_states")
    pub.put(_joints(1))
    pub.seq += 3  # three samples lost on the way
    pub.put(_joints(2))
    Publisher(a, "panda/joint_states").put(_joints(3))  # a restarted node: a new publisher, numbering from 0
    _wait_for(lambda: len(got) == 3)
    sub.close()
    counts = sub.counts["panda/joint_states"]
    assert counts.gaps == 3 and counts.dropped == 0  # lost on the way, not discarded by a full queue
    assert counts.publishers == 2


def test_services_answer_fail_loudly_and_time_out(pair):
    a, b = pair
    echo = Service(a, "panda/service/echo", lambda p: p[::-1])
    broken = Service(a, "panda/service/broken", lambda p: 1 // 0)
    assert call(b, "panda/service/echo", b"abc", timeout=5) == b"cba"
    with pytest.raises(TransportError, match="ZeroDivisionError"):
        call(b, "panda/service/broken", timeout=5)
    with pytest.raises(TransportError, match="no answer from panda/service/missing"):
        call(b, "panda/service/missing", timeout=1)
    echo.close()
    broken.close()


def test_a_plain_zenoh_client_decodes_with_descriptors_fetched_over_zenoh(pair):
    """Only zenoh and protobuf on the client side: the encoding names the type, the schema service the layout."""
    a, b = pair
    schemas = SchemaService(a)
    samples = []
    raw_sub = b.declare_subscriber("panda/joint_states", lambda s: samples.append(s))
    time.sleep(0.3)
    Publisher(a, "panda/joint_states").put(_joints(42))
    _wait_for(lambda: samples)
    sample = samples[0]
    encoding = str(sample.encoding)
    assert encoding == "application/protobuf;foxglove.JointStates"
    type_name = encoding.split(";", 1)[1]
    reply = next(iter(b.get(f"schemas/{type_name}", timeout=5)))
    files = descriptor_pb2.FileDescriptorSet.FromString(reply.ok.payload.to_bytes())
    pool = descriptor_pool.DescriptorPool()
    for proto in files.file:
        pool.Add(proto)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(type_name))
    decoded = cls.FromString(sample.payload.to_bytes())
    assert decoded.joints[0].name == "panda_joint1"
    assert decoded.joints[0].position == pytest.approx(0.042)
    assert decoded.timestamp.nanos == 42
    raw_sub.undeclare()
    schemas.close()


def test_config_files_are_used_as_given(tmp_path):
    with pytest.raises(TransportError, match="does not exist"):
        open_session(config_file=tmp_path / "missing.json5")
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: ")
    with pytest.raises(TransportError, match="not valid"):
        open_session(config_file=bad)
    port = next(_PORTS)
    good = tmp_path / "zenoh.json5"
    good.write_text(
        f'{{ mode: "peer", listen: {{ endpoints: ["tcp/127.0.0.1:{port}"] }}, '
        "scouting: { multicast: { enabled: false } } }"
    )
    session = open_session(config_file=good)
    other = open_session(connect=[f"tcp/127.0.0.1:{port}"])  # reaches it on the file's endpoint
    time.sleep(0.3)
    got = []
    sub = Subscriber(other, "panda/joint_states", got.append)
    time.sleep(0.3)
    Publisher(session, "panda/joint_states").put(_joints(1))
    _wait_for(lambda: got)
    sub.close()
    other.close()
    session.close()
    assert isinstance(zenoh.Config.from_file(str(good)), zenoh.Config)


def _shared_memory_maps() -> set[str]:
    return {line.split()[-1] for line in open("/proc/self/maps") if line.rstrip().endswith(".zenoh")}


def test_large_samples_travel_without_shared_memory(pair):
    """Zenoh's shared-memory pools stay mapped in every receiver after their publisher exits (zenoh#2787): a
    recorder would grow 17 MiB for each robot restart. Camera-sized samples must cross by loopback TCP instead."""
    a, b = pair
    before = _shared_memory_maps()
    got = []
    sub = b.declare_subscriber("panda/camera/agentview/image", lambda s: got.append(len(s.payload.to_bytes())))
    time.sleep(0.3)
    for _ in range(5):
        a.put("panda/camera/agentview/image", b"\xff" * 200_000)  # well over zenoh's 3 KiB shared-memory threshold
    _wait_for(lambda: len(got) == 5)
    sub.undeclare()
    assert got == [200_000] * 5
    assert _shared_memory_maps() - before == set()


def test_a_robot_steps_burst_fits_the_transmit_queue():
    """A robot publishes a control step's messages at once (two cameras' depth and colour, 80 KiB and more); with
    Zenoh's default queue of 2 batches a publisher short of CPU dropped the tail of each step (soak: 757 gaps)."""
    conf = session_config()
    queue = json.loads(conf.get_json("transport/link/tx/queue/size"))
    batch = json.loads(conf.get_json("transport/link/tx/batch_size"))
    assert queue["data"] * batch >= 1_000_000  # a dozen steps
    assert json.loads(conf.get_json("transport/shared_memory/enabled")) is False
