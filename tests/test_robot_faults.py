"""Hostile input and faults at the robot node (issue 14, faults 1 and 2): every command is clamped or rejected
before the solver, every sample on ``<robot>/command`` is counted once, plain Zenoh clients can drive the robot,
and a robot whose loop dies anyway says why.

Real parts: PLACO and MuJoCo, robot nodes on loopback Zenoh sessions, a `reel router` process, real episodes.
"""

from __future__ import annotations

import json
import math
import threading
import time

import numpy as np
import pytest
import zenoh

from roboreel.cli.main import main as reel
from roboreel.control import panda
from roboreel.control.controller import JointImpedanceController
from roboreel.control.loop import RobotLoop
from roboreel.control.robot_node import RobotNode, RobotNodeConfig
from roboreel.control.safety import SafetyFilter, SafetyLimits
from roboreel.recorder.recorder_node import RecorderNode
from roboreel.recorder.session import RecordingSession, RobotStopped, SessionConfig
from roboreel.replay.actions import command_counts
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.index import episodes_in
from roboreel.schemas import codec
from roboreel.schemas import messages as m
from roboreel.schemas.command import COMMAND_COUNTS, ROBOT_STOPPED, Command
from roboreel.schemas.operator import Decision
from roboreel.schemas.transport import Publishers, Subscriber, TransportError, call, encoding_for, open_session
from tests.nodes import live_robot, running_router, wait_until

TASK = "pick_place_cube"
HUGE_QUATERNION = [0.5, 0.0, 0.4, 1e200, 1e200, 0.0, 0.0]  # fault 1: PLACO's QP returned NaN, the loop died


def _cmd(space: str, values, gripper: float = 0.0) -> Command:
    return Command(space, np.array(values, dtype=float), gripper)


# --- fault 1: no finite command reaches the solver unchecked --------------------------------------
HOSTILE = [
    ("ee_pose", HUGE_QUATERNION, 0.0, "out of range"),
    ("ee_pose", [0.5, 0.0, 0.4, 0.0, 0.0, 0.0, 0.0], 0.0, "out of range"),  # zero quaternion
    ("ee_pose", [0.5, 0.0, 0.4, 5e-324, 0.0, 0.0, 0.0], 0.0, "out of range"),  # denormal: zero to every norm
    ("ee_pose", [0.5, 0.0, 0.4, 1.5, 0.0, 0.3, 0.0], 0.0, "clamped"),  # not unit, but a rotation: normalised
    ("ee_pose", [1e308, -1e308, 1e308, 1.0, 0.0, 0.0, 0.0], 0.0, "clamped"),  # into the workspace box
    ("ee_delta", [1e308, 1e308, 1e308, -1e308, 1e308, 1e308], 0.0, "clamped"),  # norms that overflow a float
    ("ee_delta", [5e-324] * 6, 0.0, "applied"),
    ("ee_delta", [0.0] * 6, 1e300, "clamped"),  # the gripper, into [-1, 1]
    ("joint_position", [1e6] * 7, 0.0, "out of range"),
    ("joint_position", list(np.degrees(panda.HOME)), 0.0, "out of range"),  # degrees for radians
    ("joint_position", list(panda.UPPER + 0.3), 0.0, "clamped"),  # a little beyond: clamped to the limits
]


@pytest.mark.parametrize(("space", "values", "gripper", "outcome"), HOSTILE)
def test_every_action_space_clamps_or_rejects_hostile_finite_values_before_the_solver(space, values, gripper, outcome):
    ctrl = JointImpedanceController()
    ctrl.reset(panda.HOME)
    before = ctrl.joint_target.copy()
    verdict = ctrl.command(_cmd(space, values, gripper), panda.HOME)
    assert verdict.outcome == outcome, verdict.why
    assert np.all(np.isfinite(ctrl.joint_target)) and np.isfinite(ctrl.finger_target)
    margin = ctrl.safety.limits.joint_margin - 1e-9
    assert np.all(ctrl.joint_target >= panda.LOWER + margin) and np.all(ctrl.joint_target <= panda.UPPER - margin)
    if not verdict:
        np.testing.assert_array_equal(ctrl.joint_target, before)
        assert verdict.why and ctrl.safety.report.reasons == {outcome: 1}


def test_a_solver_failure_rejects_the_command_and_the_robot_holds_its_target():
    """With the quaternion check opened wide, the huge quaternion reaches PLACO, whose QP really fails."""
    ctrl = JointImpedanceController(SafetyFilter(SafetyLimits(quaternion_norm=(0.0, math.inf))))
    ctrl.reset(panda.HOME)
    verdict = ctrl.command(_cmd("ee_pose", HUGE_QUATERNION), panda.HOME)
    assert verdict.outcome == "solver failure" and "QPError" in verdict.why
    np.testing.assert_array_equal(ctrl.joint_target, panda.HOME)
    assert ctrl.command(_cmd("ee_delta", [0.01, 0, 0, 0, 0, 0]), panda.HOME).outcome == "applied"
    assert not np.allclose(ctrl.joint_target, panda.HOME), "the solver works again for the next command"


def test_a_command_that_broke_the_solver_leaves_the_robot_node_stepping():
    with live_robot(speed=2.0) as (robot, session, _, thread):
        actions: list = []
        sub = Subscriber(session, "panda/action", actions.append)
        publishers = Publishers(session)
        try:
            stamp = robot.loop.obs_stamp
            publishers.put("panda/command", _cmd("ee_pose", HUGE_QUATERNION).to_action(stamp=0, obs_stamp=stamp,
                                                                                         source="test"))  # fmt: skip
            steps = robot.stats.control_steps
            wait_until(lambda: robot.stats.control_steps > steps + 5 or not thread.is_alive(), what="steps")
            assert thread.is_alive() and robot.failure is None, robot.stats.last_error
            assert robot.stats.commands["out of range"] == 1 and "norm 1.41e+200" in robot.stats.last_rejection
            json.loads(call(session, "panda/service/info", b"{}"))  # the services answer
            publishers.put("panda/command", _cmd("ee_delta", [0, 0, 0.01, 0, 0, 0]).to_action(
                stamp=0, obs_stamp=robot.loop.obs_stamp, source="test"))  # fmt: skip
            wait_until(lambda: robot.stats.commands["applied"] == 1, what="the next command applied")
            sub.drain()
            assert [a.message.space for a in actions] == ["ee_delta"], "the rejected one is not an applied action"
        finally:
            sub.close()
            publishers.close()


# --- the loop dies anyway: the node says why ------------------------------------------------------
class _Diverging(RuntimeError):
    pass


def _break(robot) -> None:
    """From now on the simulation fails: an error no command check can foresee (the loop's last line of defence)."""

    def advance(nstep: int) -> None:
        raise _Diverging("the physics diverged")

    robot.loop.env.advance = advance


class _StillOperator:
    """Holds still; at its third observation the robot's simulation breaks."""

    name = source = "scripted"

    def __init__(self, robot) -> None:
        self.robot = robot

    def begin(self, seed: int, info: dict) -> None:
        pass

    def act(self, observation) -> Decision:
        if observation.step == 3:
            _break(self.robot)
        return Decision(command=_cmd("ee_delta", [0.0] * 6))


def test_a_robot_whose_loop_dies_says_why_and_the_recorder_closes_the_episode_as_unknown(tmp_path):
    with live_robot(speed=0.0) as (robot, session, _, thread):
        recorder = RecorderNode(session, tmp_path, ("panda/**",))
        config = SessionConfig(TASK, 1, max_steps=50, observation_timeout=30.0)
        recording = RecordingSession(session, recorder, _StillOperator(robot), config)
        try:
            started = time.monotonic()
            with pytest.raises(RobotStopped, match="the robot node stopped: _Diverging: the physics diverged"):
                recording.record_episode(0)
            assert time.monotonic() - started < 10, "told at once, not after the observation timeout"
        finally:
            recording.close()
            recorder.close()
        thread.join(10)
        assert not thread.is_alive() and robot.stopped.endswith("the physics diverged")
        with pytest.raises(TransportError, match="the robot node stopped: _Diverging: the physics diverged"):
            call(session, "panda/service/info", b"{}")
    (path,) = episodes_in(tmp_path)
    with EpisodeReader(path) as episode:
        (outcome,) = [r.message for r in episode.messages(["episode/outcome"])]
        logs = [r.message for r in episode.messages(["panda/log"])]
    assert outcome.outcome == "unknown" and outcome.reason.endswith("_Diverging: the physics diverged")
    assert [log.name for log in logs if log.name == ROBOT_STOPPED] == [ROBOT_STOPPED]


def test_reel_robot_exits_non_zero_with_the_reason_when_its_loop_dies(tmp_path, monkeypatch, capsys):
    def step(self, command, **kwargs):
        raise _Diverging("the physics diverged")

    monkeypatch.setattr(RobotLoop, "step", step)
    with running_router(tmp_path) as router:
        started = time.monotonic()
        code = reel(["robot", "--task", TASK, "--router", router, "--duration", "120"])
    out = capsys.readouterr()
    assert code == 1 and time.monotonic() - started < 100
    assert "the robot node stopped: _Diverging: the physics diverged" in out.err
    assert "control steps" in out.out, "the summary is still printed"


# --- fault 2: every sample counted, plain clients, only taken commands recorded ---------------------
def _plain_session(endpoint: str) -> zenoh.Session:
    """What any Zenoh client opens: no roboreel code."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    return zenoh.open(conf)


def test_a_plain_zenoh_client_moves_the_robot(tmp_path):
    """zenoh, the generated Action class and foxglove's PoseInFrame only: no attachment, no roboreel helper."""
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame

    from roboreel.schemas.proto.roboreel.action_pb2 import Action

    with live_robot(speed=2.0) as (robot, _, endpoint, _thread):
        client = _plain_session(endpoint)
        heights: list[float] = []
        ee = client.declare_subscriber(
            "panda/ee_pose", lambda s: heights.append(PoseInFrame.FromString(s.payload.to_bytes()).pose.position.z)
        )
        try:
            wait_until(lambda: heights, what="ee_pose")
            start = heights[-1]
            up = Action(space="ee_delta", values=[0, 0, 0.02, 0, 0, 0], gripper=-1.0, source="plain")
            for _ in range(40):
                client.put("panda/command", up.SerializeToString(), encoding="application/protobuf;roboreel.Action")
                time.sleep(0.02)
            time.sleep(0.3)
            assert heights[-1] - start > 0.1, (start, heights[-1])
            wait_until(lambda: robot.stats.counted == 40, what="every command counted")
            assert robot.stats.commands["unstamped"] > 5
            assert robot.stats.commands["unstamped"] + robot.stats.commands["superseded"] == 40
        finally:
            ee.undeclare()
            client.close()


def test_every_sample_is_counted_once_and_only_what_the_robot_took_is_recorded():
    with live_robot(speed=2.0) as (robot, session, endpoint, _thread):
        actions, logs = [], []
        subs = [Subscriber(session, "panda/action", actions.append), Subscriber(session, "panda/log", logs.append)]
        publishers = Publishers(session)
        client = _plain_session(endpoint)
        action_encoding = str(encoding_for("roboreel.Action"))

        def roboreel_put(command) -> None:
            """Through roboreel's publisher (attachment and all): a Command, or an Action that is not one."""
            stamp = robot.loop.obs_stamp
            if isinstance(command, Command):
                command = command.to_action(stamp=0, obs_stamp=stamp, source="t")
            publishers.put("panda/command", command)

        def plain_put(payload: bytes, encoding: str | None = action_encoding) -> None:
            client.put("panda/command", payload, **({"encoding": encoding} if encoding else {}))

        still = m.Action(space="ee_delta", values=[0.0] * 6).SerializeToString()
        sends = [
            ("undecodable", lambda: plain_put(b"\xff\xff\xff")),
            (
                "wrong type",
                lambda: plain_put(m.JointStates().SerializeToString(), str(encoding_for("foxglove.JointStates"))),
            ),
            ("wrong encoding", lambda: plain_put(b'{"space": "ee_delta"}', "text/json")),
            ("wrong encoding", lambda: plain_put(still, None)),  # no encoding at all
            ("malformed", lambda: roboreel_put(m.Action(space="ee_delta", values=[0.0] * 3))),
            ("malformed", lambda: roboreel_put(m.Action(space="twist", values=[0.0] * 6))),
            ("non-finite", lambda: roboreel_put(_cmd("ee_delta", [math.nan, 0, 0, 0, 0, 0]))),
            ("out of range", lambda: roboreel_put(_cmd("ee_pose", HUGE_QUATERNION))),
            ("applied", lambda: roboreel_put(_cmd("ee_delta", [0, 0, 0.001, 0, 0, 0]))),
            ("clamped", lambda: roboreel_put(_cmd("ee_delta", [0, 0, 0.5, 0, 0, 0]))),
            ("unstamped", lambda: plain_put(still)),
        ]
        try:
            for sent, (_, send) in enumerate(sends, start=1):
                send()
                wait_until(lambda sent=sent: robot.stats.counted == sent, what=f"sample {sent} counted")
            steps = robot.stats.control_steps
            wait_until(lambda: robot.stats.control_steps > steps + 2, what="the counts logged")
            for sub in subs:
                sub.drain()
            expected: dict[str, int] = {}
            for outcome, _ in sends:
                expected[outcome] = expected.get(outcome, 0) + 1
            assert {k: v for k, v in robot.stats.commands.items() if v} == expected
            assert robot.stats.arrived == len(sends) and robot.failure is None
            values = [a.message.values for a in actions]
            assert len(values) == 3 and np.all(np.isfinite(np.concatenate(values))), "taken commands only"
            assert codec.to_ns(actions[-1].message.obs_stamp) > 0, "a plain client's command answers an observation"
            logged: dict[str, int] = {}
            for log in logs:
                if log.message.name == COMMAND_COUNTS:
                    for outcome, n in json.loads(log.message.message)["counts"].items():
                        logged[outcome] = logged.get(outcome, 0) + n
            assert logged == {k: v for k, v in expected.items() if k != "applied"}
        finally:
            for sub in subs:
                sub.close()
            publishers.close()
            client.close()


class _Bystanders:
    """Holds still for ``steps`` observations while a stray client sends the robot garbage and commands that answer
    no observation, then ends."""

    name = source = "scripted"

    def __init__(self, client: zenoh.Session, garbage: int, steps: int = 12) -> None:
        self.client, self.garbage, self.steps = client, garbage, steps

    def begin(self, seed: int, info: dict) -> None:
        pass

    def act(self, observation) -> Decision:
        if observation.step == 3:
            stray = m.Action(space="ee_delta", values=[0.05, 0, 0, 0, 0, 0]).SerializeToString()
            for _ in range(self.garbage):
                self.client.put("panda/command", b"\xff\xff", encoding="application/protobuf;roboreel.Action")
                self.client.put("panda/command", stray, encoding="application/protobuf;roboreel.Action")
        if observation.step == self.steps:
            return Decision(event="failure", reason="enough")
        return Decision(command=_cmd("ee_delta", [0.0, 0, 0.0005, 0, 0, 0]))


def test_an_episode_keeps_the_counts_of_what_its_robot_rejected(tmp_path):
    with live_robot(speed=0.0) as (robot, session, endpoint, _thread):
        client = _plain_session(endpoint)
        recorder = RecorderNode(session, tmp_path, ("panda/**",))
        recording = RecordingSession(session, recorder, _Bystanders(client, 10), SessionConfig(TASK, 1))
        try:
            result = recording.record_episode(0)
        finally:
            recording.close()
            recorder.close()
            client.close()
    counts = command_counts(result.path)
    assert counts == {"applied": 12, "undecodable": 10, "superseded": 10}, "strays never displace the answers"
    assert robot.stats.commands["undecodable"] == 10 and robot.stats.missed_steps == 0, "lock-step kept"


def test_a_request_to_a_stopped_robot_node_is_answered_at_once():
    """A stop between two episodes (SIGTERM at a reset) must not leave the caller waiting for ANSWER_TIMEOUT."""
    session = open_session()
    node = RobotNode(session, RobotNodeConfig(task="pick_place_cube"))
    stop = threading.Event()
    thread = threading.Thread(target=node.run, args=(stop,), daemon=True)
    thread.start()
    try:
        assert json.loads(call(session, "panda/service/info", b"{}", timeout=60))["task"] == "pick_place_cube"
        stop.set()
        thread.join(10)
        began = time.monotonic()
        with pytest.raises(TransportError, match="asked to stop"):
            call(session, "panda/service/reset", b"{}", timeout=30)
        assert time.monotonic() - began < 5
    finally:
        stop.set()
        node.close()
        session.close()
