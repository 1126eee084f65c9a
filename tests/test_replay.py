"""`reel replay`: an episode republished over Zenoh into a recorder comes back as the same messages."""

from __future__ import annotations

import socket
import time
from collections import defaultdict
from pathlib import Path

import pytest

from roboreel.cli.main import main
from roboreel.recorder.recorder_node import RecorderNode
from roboreel.recorder.synthetic import SyntheticSpec, write_synthetic_episode
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.replayer import Replayer, ReplayOptions
from roboreel.schemas.episode_meta import EpisodeMetadata
from roboreel.schemas.transport import open_router, open_session
from tests.conftest import T0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _data(path: Path, start: int | None = None, end: int | None = None) -> dict[str, list[tuple[bytes, int]]]:
    """Per data topic, the payloads and message stamps in order (the episode's own records left out)."""
    out: dict[str, list[tuple[bytes, int]]] = defaultdict(list)
    with EpisodeReader(path) as reader:
        for raw in reader.iter_raw(start=start, end=end):
            if not raw.topic.startswith(("episode/", "recorder/")):
                out[raw.topic].append((raw.data, raw.publish_time))
    return dict(out)


@pytest.fixture
def source(tmp_path) -> Path:
    """One second of a synthetic episode: joint states at 100 Hz, actions, a JPEG camera at 10 Hz."""
    return write_synthetic_episode(tmp_path / "src", "source", SyntheticSpec(duration_s=1.0), start_ns=T0)


@pytest.fixture
def router_and_recorder(tmp_path):
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    router = open_router(endpoint)
    session = open_session(connect=[endpoint])
    node = RecorderNode(session, tmp_path / "out", ("panda/**",))
    time.sleep(0.5)  # the subscription reaches the router
    yield endpoint, node
    node.close()
    session.close()
    router.close()


def _wait_for(node: RecorderNode, expected: int, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while sum(c.received for c in node.topic_counts().values()) < expected and time.monotonic() < deadline:
        time.sleep(0.05)


def test_replaying_into_a_recorder_reproduces_the_episodes_messages(source, router_and_recorder):
    endpoint, node = router_and_recorder
    recorded = _data(source)
    node.start(EpisodeMetadata(episode_id="replayed", source="replay", task_id="synthetic"))
    code = main(["replay", str(source), "--as-fast-as-possible", "--router", endpoint])
    assert code == 0
    _wait_for(node, sum(len(v) for v in recorded.values()))
    path, counts = node.finish("success")
    assert counts.dropped == {} and counts.gaps == {}
    assert _data(path) == recorded  # same topics, counts, payloads and stamps, in the same order


def test_a_window_of_topics_and_time_is_replayed_at_its_pace(source):
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    a, b = open_session(listen=[endpoint]), open_session(connect=[endpoint])
    try:
        got: list = []
        sub = b.declare_subscriber("**", lambda s: got.append((str(s.key_expr), s.payload.to_bytes())))
        time.sleep(0.3)
        options = ReplayOptions(speed=2.0, topics=("*/joint_states",), prefix="again", start_s=0.25, end_s=0.75)
        with Replayer(a, source, options) as replayer:
            stats = replayer.run()
        time.sleep(0.3)
        sub.undeclare()
    finally:
        b.close()
        a.close()
    with EpisodeReader(source) as reader:
        first = next(i.start_ns for i in reader.topics() if i.topic == "panda/joint_states")
    window = _data(source, first + int(0.25e9), first + int(0.75e9))["panda/joint_states"]
    assert stats.published == {"panda/joint_states": len(window)}
    assert [payload for _, payload in got] == [payload for payload, _ in window]
    assert {key for key, _ in got} == {"again/panda/joint_states"}
    assert stats.seconds >= 0.9 * 0.5 / 2.0  # half a second of recording at twice its speed


def test_nothing_to_replay_is_a_clear_error(source, router_and_recorder, capsys):
    endpoint, _node = router_and_recorder
    code = main(["replay", str(source), "--topics", "nothing/**", "--router", endpoint])
    assert code == 2
    assert "nothing to replay" in capsys.readouterr().err


def test_a_session_that_has_just_joined_replays_its_first_messages_to_the_recorder(source, router_and_recorder):
    """A put from a session that does not yet know the recorder's subscription is dropped on the sending side."""
    endpoint, node = router_and_recorder
    recorded = _data(source)
    node.start(EpisodeMetadata(episode_id="replayed", source="replay", task_id="synthetic"))
    session = open_session(connect=[endpoint])  # joined a moment before the first message goes out
    try:
        with Replayer(session, source, ReplayOptions(as_fast_as_possible=True)) as replayer:
            replayer.run()
    finally:
        session.close()
    _wait_for(node, sum(len(v) for v in recorded.values()), timeout=5.0)
    path, _ = node.finish("success")
    assert _data(path) == recorded
