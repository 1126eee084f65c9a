"""Fuzzing a live robot node (issue 14, build item 4): whatever reaches ``panda/command``, the node stays up, no
state it publishes holds a NaN, and every sample is counted in exactly one outcome.

Hypothesis draws each sample: an ``Action`` with any space, any number of values and any doubles (NaN, inf, huge,
denormal) in every field, answering the latest observation, none or a random time; random bytes; empty payloads;
protobufs of other types; under the right encoding, a wrong one or none, with roboreel's attachment, none or a
random one. Each is sent once the previous has reached the node, so the ring in front of it never overflows (what
a full ring discards is the transport's count, not the robot's). ``ROBOREEL_FUZZ_EXAMPLES`` sets how many samples
(default 300, quick enough for every run; the issue's acceptance run is ``ROBOREEL_FUZZ_EXAMPLES=10000``).
"""

from __future__ import annotations

import json
import math
import os
import time

import numpy as np
from google.protobuf.message import Message
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from roboreel.control.robot_node import COMMAND_OUTCOMES, REJECTIONS
from roboreel.schemas import codec
from roboreel.schemas import messages as m
from roboreel.schemas.command import COMMAND_COUNTS, HOLD, SPACES
from roboreel.schemas.transport import Publisher, Received, Subscriber, call, encoding_for
from tests.nodes import live_robot, wait_until
from tests.test_robot_faults import _plain_session

EXAMPLES = int(os.environ.get("ROBOREEL_FUZZ_EXAMPLES", "300"))

EDGES = [0.0, -0.0, 1.0, -1.0, 1e308, -1e308, 1.7976931348623157e308, 5e-324, -5e-324, 1e-310, math.nan, math.inf]
DOUBLES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True),
    st.sampled_from([*EDGES, -math.inf]),
    st.floats(-3.0, 3.0),  # plausible values reach IK and the clamps
)
ACTION_ENCODING = str(encoding_for("roboreel.Action"))
OTHER_ENCODINGS = ["application/protobuf;no.such.Type", "application/protobuf", "text/plain", "application/json"]
ENCODINGS = st.sampled_from([ACTION_ENCODING, str(encoding_for("foxglove.JointStates")), *OTHER_ENCODINGS, None])
OTHER_TYPES = st.sampled_from([m.JointStates, m.PoseInFrame, m.SimState, m.Log, m.TaskStatus, m.Tensor])


@st.composite
def actions(draw) -> tuple[Message, str]:
    """An Action, and which obs_stamp it gets when sent: the latest observation's, none, or the one drawn."""
    space = draw(st.one_of(st.sampled_from([*SPACES, HOLD]), st.text(max_size=12)))
    n = SPACES.get(space, 0)
    values = draw(st.one_of(st.lists(DOUBLES, min_size=n, max_size=n), st.lists(DOUBLES, max_size=9)))
    msg = m.Action(space=space, values=values, gripper=draw(DOUBLES), source=draw(st.text(max_size=12)))
    stamp = draw(st.sampled_from(["latest", "none", "drawn"]))
    if stamp == "drawn":
        msg.obs_stamp.seconds = draw(st.integers(-(2**63), 2**63 - 1))
        msg.obs_stamp.nanos = draw(st.integers(-(2**31), 2**31 - 1))
    return msg, stamp


@st.composite
def samples(draw) -> tuple[str, bytes, str | None, bytes | None, Message | None, str]:
    """(route, payload, encoding, attachment, action, stamp): route "roboreel" goes through roboreel's publisher
    (its attachment, the Action encoding), "plain" through a bare Zenoh put."""
    kind = draw(st.sampled_from(["action", "action", "action", "bytes", "empty", "other type"]))
    action, stamp = draw(actions()) if kind == "action" else (None, "")
    if kind == "bytes":
        payload = draw(st.binary(max_size=96))
    elif kind == "empty":
        payload = b""
    elif kind == "other type":
        payload = draw(OTHER_TYPES)().SerializeToString()
    else:
        payload = b""  # serialized when sent, with its stamp
    route = draw(st.sampled_from(["roboreel", "plain"]))
    encoding = ACTION_ENCODING if route == "roboreel" else draw(ENCODINGS)
    attachment = None if route == "roboreel" else draw(st.one_of(st.none(), st.binary(min_size=24, max_size=24),
                                                                 st.binary(max_size=40)))  # fmt: skip
    return route, payload, encoding, attachment, action, stamp


def _finite(message: Message) -> bool:
    """Whether every float in ``message`` (and in the messages inside it, tensors' data included) is finite."""
    for field, value in message.ListFields():
        items = list(value.values()) if _is_map(field) else value if field.is_repeated else [value]
        if field.type in (field.TYPE_DOUBLE, field.TYPE_FLOAT):
            if not all(math.isfinite(v) for v in items):
                return False
        elif field.type == field.TYPE_MESSAGE:
            tensors = field.message_type.full_name == "roboreel.Tensor"
            if not all(np.all(np.isfinite(codec.array(t))) if tensors else _finite(t) for t in items):
                return False
    return True


def _is_map(field) -> bool:
    return field.type == field.TYPE_MESSAGE and field.message_type.GetOptions().map_entry


def test_no_command_stops_the_robot_or_goes_uncounted():
    with live_robot(speed=4.0) as (robot, session, endpoint, thread):
        published, poisoned, logs = [0], [], []

        def check(received: Received) -> None:
            if received.topic == "panda/command":  # what this test sends, not what the robot publishes
                return
            published[0] += 1
            if not _finite(received.message):
                poisoned.append(received)

        watch = Subscriber(session, "panda/**", check)  # everything the robot publishes, its log included
        log = Subscriber(session, "panda/log", logs.append)
        publisher = Publisher(session, "panda/command")
        client = _plain_session(endpoint)
        sent = [0]
        started = time.monotonic()

        @settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=False,
                  suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])  # fmt: skip
        @given(samples())
        def send(sample) -> None:
            route, payload, encoding, attachment, action, stamp = sample
            if action is not None:
                if stamp == "latest":
                    codec.set_ns(action.obs_stamp, robot.loop.obs_stamp)
                payload = action.SerializeToString()
            if route == "roboreel":
                publisher.put_serialized(payload, -1)
            else:
                options = {k: v for k, v in (("encoding", encoding), ("attachment", attachment)) if v is not None}
                client.put("panda/command", payload, **options)
            sent[0] += 1
            deadline = time.monotonic() + 10
            while robot.stats.arrived < sent[0]:
                assert time.monotonic() < deadline, f"sample {sent[0]} never reached the robot"
                time.sleep(0.0002)
            assert thread.is_alive(), robot.stats.last_error

        try:
            send()
            fuzz_s = time.monotonic() - started
            assert sent[0] >= EXAMPLES * 0.9  # hypothesis may stop early on exhausting what it can draw
            wait_until(lambda: robot.stats.counted == sent[0], what="every sample counted")
            steps = robot.stats.control_steps
            wait_until(lambda: robot.stats.control_steps > steps + 2, what="the counts logged")
            watch.drain(), log.drain()
            assert thread.is_alive() and robot.failure is None, robot.stats.last_error
            counts = robot.stats.commands
            assert list(counts) == list(COMMAND_OUTCOMES) and sum(counts.values()) == sent[0] == robot.stats.arrived
            logged = {}
            for line in logs:
                if line.message.name == COMMAND_COUNTS:
                    for outcome, n in json.loads(line.message.message)["counts"].items():
                        logged[outcome] = logged.get(outcome, 0) + n
            assert logged == {k: v for k, v in counts.items() if k not in ("applied", "hold") and v}
            assert not poisoned, f"{len(poisoned)} published messages hold NaN or inf, e.g. {poisoned[0].topic}"
            assert published[0] > 100 and robot.stats.control_steps > 10
            state = m.SimState.FromString(call(session, "panda/service/state", b""))
            assert np.all(np.isfinite(codec.array(state.qpos))) and np.all(
                np.isfinite(robot.env.controller.joint_target)
            )
            assert counts["applied"] + counts["clamped"] > 0 and sum(counts[c] for c in REJECTIONS) > 0
            happened = {outcome: n for outcome, n in counts.items() if n}
            print(f"\nfuzz: {sent[0]} samples in {fuzz_s:.1f} s; {happened}")
        finally:
            for sub in (watch, log):
                sub.close()
            publisher.close()
            client.close()
