"""Recording over Zenoh with real nodes: in one process, and as separate processes killed with SIGKILL.

The robot node steps the real MuJoCo Panda and the scripted expert operates it through
the published state, exactly as `reel record` does; the simulation runs faster than real
time (``--speed``) to keep the tests short.
"""

from __future__ import annotations

import itertools
import signal
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
from mcap.reader import make_reader

from roboreel.cli.main import main
from roboreel.control.env import PandaEnv
from roboreel.control.tasks.loader import load_task_file
from roboreel.replay.check import check_episode
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.index import episodes_in, scan
from roboreel.schemas import codec
from roboreel.schemas.command import MISSED_STEP
from roboreel.schemas.transport import AWAKE_GAP, AwakeTimer, Subscriber, open_session
from tests.nodes import REEL, running_router, spawn

TASK = "pick_place_cube"


def _sequences(path: Path) -> dict[str, list[int]]:
    """MCAP sequence numbers per topic, in log-time order (the recorder keeps the publishers' numbers)."""
    out: dict[str, list[int]] = {}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append(message.sequence)
    return out


def _assert_complete(path: Path) -> None:
    """Every sequence number between a topic's first and last recorded message is in the episode."""
    for topic, seqs in _sequences(path).items():
        if topic.startswith(("episode/", "recorder/")):
            continue
        assert sorted(seqs) == list(range(min(seqs), max(seqs) + 1)), f"{path.name}: {topic} is missing messages"


def _assert_actions_answer_recorded_observations(path: Path) -> None:
    with EpisodeReader(path) as episode:
        observed = {record.publish_time for record in episode.iter_raw(["panda/sim_state"])}
        actions = [record.message for record in episode.messages(["panda/action"])]
    assert actions, f"{path.name} has no actions"
    stamps = [codec.to_ns(a.obs_stamp) for a in actions]
    assert all(s in observed for s in stamps), "an action answers an observation that is not in the episode"


def test_record_in_one_process_writes_checked_successful_episodes(tmp_path, capsys):
    out = tmp_path / "demos"
    args = ["--task", TASK, "--device", "scripted", "--episodes", "2", "--out", str(out), "--speed", "4"]
    code = main(["record", *args, "--cameras", "agentview", "--image-size", "64"])
    assert code == 0
    summary = capsys.readouterr().out
    assert "late actions" in summary and "a step old" not in summary, "at four times real time the expert keeps up"
    episodes = episodes_in(out)
    assert len(episodes) == 2
    for path in episodes:
        problems = check_episode(path)
        assert not problems, problems
        _assert_complete(path)
        _assert_actions_answer_recorded_observations(path)
        with EpisodeReader(path) as episode:
            assert episode.metadata.outcome == "success"
            assert episode.metadata.source == "scripted"
            topics = {t.topic for t in episode.topics()}
            assert {"panda/joint_states", "panda/sim_state", "panda/action", "teleop/command"} <= topics
            camera = "panda/cameras/agentview"
            assert {f"{camera}/rgb/compressed", f"{camera}/depth", f"{camera}/calibration"} <= topics
            assert "model.xml" in episode.attachments()
    index = scan(out)
    assert index.height == 2 and set(index["outcome"]) == {"success"}
    _assert_resimulates(episodes[0], tmp_path)


def test_late_actions_are_those_applied_a_control_period_after_what_they_answer(tmp_path):
    from roboreel.recorder.episode_writer import EpisodeWriter
    from roboreel.replay.actions import late_actions
    from roboreel.schemas.command import Command
    from roboreel.schemas.episode_meta import EpisodeMetadata

    writer = EpisodeWriter(tmp_path, EpisodeMetadata(episode_id="lag", task_id=TASK))
    period, t0 = 50_000_000, 1_700_000_000_000_000_000
    for k in range(20):
        applied = t0 + k * period
        lag = period if k % 4 == 0 else 2_000_000  # every fourth one answers the observation before the last
        action = Command("ee_delta", np.zeros(6), -1.0).to_action(stamp=applied, obs_stamp=applied - lag, source="test")
        writer.write("panda/action", action, log_time=applied)
    assert late_actions(writer.close("success")) == (5, 20)


def test_an_episode_that_ended_before_its_first_action_counts_none_and_cannot_be_replayed(tmp_path):
    """A scripted expert that gives up at its first step (LIBERO-Goal's bowl under a drawer with no room to move it)
    records an episode without ``panda/action``: the recording's summary counts no late action for it, where it
    used to stop the whole recording; a replay of it still fails naming the file."""
    from roboreel.recorder.episode_writer import EpisodeWriter
    from roboreel.replay.actions import command_counts, late_actions, recorded_actions
    from roboreel.replay.episode_reader import MissingTopicError
    from roboreel.schemas.episode_meta import EpisodeMetadata

    writer = EpisodeWriter(tmp_path, EpisodeMetadata(episode_id="gave-up", task_id=TASK))
    path = writer.close("failure")
    assert late_actions(path) == (0, 0)
    assert command_counts(path) == {}
    with pytest.raises(MissingTopicError, match="gave-up"):
        recorded_actions(path)


def _assert_resimulates(path: Path, tmp_path: Path) -> None:
    """From the attached task, two consecutive sim_states: one control period of physics from the first, with the
    servo targets the second was reached under, lands bit for bit on the second. The attached MuJoCo XML
    compiles on its own and agrees to its printed precision."""
    with EpisodeReader(path) as episode:
        attachments = episode.attachments()
        states = [r.message for r in episode.messages(["panda/sim_state"])]
    task_file = tmp_path / "task.yaml"
    task_file.write_bytes(attachments["task.yaml"][1])
    model = PandaEnv(load_task_file(task_file)).model
    xml_model = mujoco.MjModel.from_xml_string(attachments["model.xml"][1].decode())
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    for m, exact in ((model, True), (xml_model, False)):
        data, target = mujoco.MjData(m), mujoco.MjData(m)
        for before, after in itertools.pairwise(states[100:111]):
            mujoco.mj_setState(m, target, codec.array(after.extra["mujoco_integration"]).astype(float), spec)
            mujoco.mj_setState(m, data, codec.array(before.extra["mujoco_integration"]).astype(float), spec)
            data.ctrl[:] = target.ctrl  # the servo targets the next command set
            mujoco.mj_step(m, data, nstep=25)
            if exact:
                np.testing.assert_array_equal(data.qpos, target.qpos)
                np.testing.assert_array_equal(data.qvel, target.qvel)
            else:
                np.testing.assert_allclose(data.qpos, target.qpos, atol=1e-4)


@pytest.fixture
def router(tmp_path):
    with running_router(tmp_path) as endpoint:
        yield endpoint


def _robot(tmp_path: Path, router: str, name: str = "robot") -> subprocess.Popen:
    return spawn("robot", "--task", TASK, "--router", router, "--speed", "3", log=tmp_path / f"{name}.log")


@pytest.fixture
def robot(tmp_path, router):
    """A `reel robot` node, three times faster than real time, connected to the router."""
    proc = _robot(tmp_path, router)
    yield proc
    proc.terminate()
    proc.wait(10)


def _joint_states_flowing(router: str, seconds: float = 1.0) -> int:
    session = open_session(connect=[router])
    got: list = []
    sub = Subscriber(session, "panda/joint_states", got.append)
    time.sleep(seconds)
    sub.close()
    session.close()
    return len(got)


def _remote_record(router: str, out: Path, episodes: int = 1, *extra: str) -> list[str]:
    """`reel record` of the scripted expert against a robot node reached through ``router``."""
    return [*REEL, "record", "--robot-remote", "--router", router, "--task", TASK, "--device", "scripted",
            "--episodes", str(episodes), "--out", str(out), *extra]  # fmt: skip


def _wait_for_episode_start(out: Path, then: float) -> None:
    """Until the recorder has opened its .part file, then ``then`` seconds more (mid-episode)."""
    deadline = time.monotonic() + 60
    while not list(out.glob("*.mcap.part")) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(then)


def _stopped_then_continued(process: subprocess.Popen, ready, seconds: float) -> str:
    """``process`` stopped (SIGSTOP) once ``ready()`` returns, continued ``seconds`` later; its output to the end."""
    try:
        ready()
        process.send_signal(signal.SIGSTOP)
        time.sleep(seconds)
        process.send_signal(signal.SIGCONT)
        return process.communicate(timeout=120)[0]
    finally:
        if process.poll() is None:
            process.kill()


def test_a_recording_stopped_longer_than_the_robot_timeout_goes_on_when_continued(tmp_path):
    """SIGSTOP (or a suspended laptop) stops the robot stepping in the process with the recorder: the silence that
    follows is the process's, not the robot's, and must not end the recording when it is continued."""
    out = tmp_path / "demos"
    argv = [*REEL, "record", "--task", TASK, "--device", "scripted", "--episodes", "1", "--out", str(out),
            "--max-steps", "400", "--robot-timeout", "1"]  # fmt: skip
    record = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    output = _stopped_then_continued(record, lambda: _wait_for_episode_start(out, 0.5), 3.0)  # 3 x the timeout
    assert record.returncode == 0, output
    (path,) = episodes_in(out)
    assert check_episode(path) == [] and scan(out)["outcome"].to_list() == ["success"], output
    with EpisodeReader(path) as episode:
        missed = [r.message for r in episode.messages(["panda/log"]) if r.message.name == MISSED_STEP]
    assert missed == [], "the robot, stopped with its commander, waited for its answer"


SLOW_COMMANDER = """
import sys, threading, time
import numpy as np
from roboreel.control.robot_node import RobotNode, RobotNodeConfig
from roboreel.recorder.recorder_node import RecorderNode
from roboreel.recorder.session import RecordingSession, SessionConfig
from roboreel.schemas.command import Command
from roboreel.schemas.operator import Decision
from roboreel.schemas.transport import open_session

class Slow:  # a policy that thinks: a stop lands while the robot waits for its answer
    name = source = "scripted"
    def begin(self, seed, info):
        pass
    def act(self, observation):
        if observation.step == 2:
            print("acting", flush=True)
        time.sleep(0.2)
        return Decision(command=Command("ee_delta", np.zeros(6), 0.0))

session = open_session()
robot, stop = RobotNode(session, RobotNodeConfig(task=sys.argv[1])), threading.Event()
loop = threading.Thread(target=robot.run, args=(stop,))
loop.start()
recorder = RecorderNode(session, sys.argv[2], ("panda/**",))
recording = RecordingSession(session, recorder, Slow(), SessionConfig(sys.argv[1], 1, max_steps=30))
result = recording.record_episode(0)
recording.close(); recorder.close(); stop.set(); loop.join(10); robot.close(); session.close()
print("missed", robot.stats.missed_steps, result.steps, flush=True)
"""


def test_a_robot_stopped_while_it_waits_for_its_commander_waits_for_the_answer_when_continued(tmp_path):
    """In lock-step the robot waits ``--command-timeout`` (1 s) for the answer to its observation: a process
    stopped longer than that (robot and commander in it) must not miss the step when it is continued."""
    script = subprocess.Popen([sys.executable, "-c", SLOW_COMMANDER, TASK, str(tmp_path)], stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)  # fmt: skip
    output = _stopped_then_continued(script, lambda: script.stdout.readline(), 2.5)  # "acting": mid-answer
    assert script.returncode == 0, output
    assert output.split()[-3:] == ["missed", "0", "30"], output


def test_a_peers_silence_is_counted_while_the_process_runs_and_a_stop_counts_as_one_look():
    timer = AwakeTimer(0.5, look=0.1)
    time.sleep(AWAKE_GAP + 0.5)  # one look after a gap this long: the process was stopped in between
    assert timer.remaining() == pytest.approx(0.4)
    looks = 1
    while timer.remaining() > 0:  # a look every 0.1 s: each gap counts in full
        time.sleep(0.1)
        looks += 1
    assert looks <= 6, "a silent peer still times out"


def test_separate_processes_record_complete_episodes(tmp_path, router, robot):
    out = tmp_path / "demos"
    record = subprocess.run(_remote_record(router, out, 2), capture_output=True, text=True, timeout=300)
    assert record.returncode == 0, record.stdout + record.stderr
    episodes = episodes_in(out)
    assert len(episodes) == 2
    for path in episodes:
        _assert_complete(path)
        _assert_actions_answer_recorded_observations(path)
        with EpisodeReader(path) as episode:
            outcome = next(episode.messages(["episode/outcome"])).message
            assert episode.metadata.outcome == "success", f"{path.name}: {outcome.reason}"
            assert dict(outcome.gaps) == {} and dict(outcome.dropped) == {}


def test_a_killed_recorder_loses_little_and_the_next_recording_starts_cleanly(tmp_path, router, robot):
    out = tmp_path / "demos"
    args = _remote_record(router, out)
    recorder = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for_episode_start(out, 2.0)
    recorder.send_signal(signal.SIGKILL)
    recorder.wait(10)
    assert robot.poll() is None, "the robot node died with the recorder"
    assert _joint_states_flowing(router) > 20, "the robot node stopped publishing"
    (part,) = out.glob("*.mcap.part")
    recovered = subprocess.run([*REEL, "log", "recover", str(part)], capture_output=True, text=True, timeout=60)
    assert recovered.returncode == 0, recovered.stdout + recovered.stderr
    (kept,) = episodes_in(out)
    with EpisodeReader(kept) as episode:
        assert sum(t.count for t in episode.topics() if t.topic == "panda/joint_states") > 50
    again = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stdout + again.stderr
    assert len(episodes_in(out)) == 2


def test_a_killed_robot_is_noted_and_the_recording_goes_on(tmp_path, router):
    robot = _robot(tmp_path, router)
    out = tmp_path / "demos"
    args = _remote_record(router, out, 1, "--max-steps", "400", "--robot-timeout", "60")
    recorder = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        _wait_for_episode_start(out, 1.5)
        robot.send_signal(signal.SIGKILL)
        robot.wait(10)
        time.sleep(1.5)
        robot = _robot(tmp_path, router, "robot2")
        output, _ = recorder.communicate(timeout=300)
        assert recorder.returncode == 0, output
        (path,) = episodes_in(out)
        with EpisodeReader(path) as episode:
            notes = [record.message.message for record in episode.messages(["recorder/log"])]
            states = [r.log_time for r in episode.iter_raw(["panda/joint_states"])]
        assert any("panda/joint_states: the publisher restarted" in note for note in notes), notes
        kill_gap = max(b - a for a, b in itertools.pairwise(states)) / 1e9
        assert kill_gap > 1.0, "the gap is in the episode"
        assert states[-1] - states[0] > (kill_gap + 1.0) * 1e9, "it kept recording after the robot came back"
    finally:
        if recorder.poll() is None:
            recorder.kill()
        robot.terminate()
        robot.wait(10)


def test_record_help_and_bad_device_are_clear(capsys):
    with pytest.raises(SystemExit):
        main(["record", "--help"])
    assert "--robot-remote" in capsys.readouterr().out
    assert main(["record", "--task", TASK, "--device", "joystick", "--out", "/tmp/x", "--speed", "4"]) == 2
    assert "unknown device 'joystick'" in capsys.readouterr().err


PLAIN_CLIENT = """
import sys, zenoh
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

conf = zenoh.Config()
conf.insert_json5("mode", '"client"')
conf.insert_json5("connect/endpoints", '["%s"]' % sys.argv[1])
session = zenoh.open(conf)
sample = session.declare_subscriber(sys.argv[2]).recv()  # blocks until the robot publishes
type_name = str(sample.encoding).split(";", 1)[1]
reply = next(iter(session.get("schemas/" + type_name, timeout=10)))
pool = descriptor_pool.DescriptorPool()
for proto in descriptor_pb2.FileDescriptorSet.FromString(reply.ok.payload.to_bytes()).file:
    pool.Add(proto)
message = message_factory.GetMessageClass(pool.FindMessageTypeByName(type_name)).FromString(sample.payload.to_bytes())
print(type_name, [j.name for j in message.joints], message.joints[0].position)
session.close()
"""


def test_a_plain_zenoh_client_decodes_what_a_separate_robot_node_publishes(tmp_path, router, robot):
    """Only zenoh and protobuf in the client (no roboreel import), against `reel router` and `reel robot`."""
    script = tmp_path / "client.py"
    script.write_text(PLAIN_CLIENT)
    done = subprocess.run(
        [sys.executable, "-I", str(script), router, "panda/joint_states"], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    assert "roboreel" not in script.read_text()
    type_name, rest = done.stdout.split(" ", 1)
    assert type_name == "foxglove.JointStates"
    assert "panda_joint1" in rest and "panda_joint7" in rest
