"""The one robot loop: lock-step stepping, policies as nodes, rollouts recorded like demonstrations.

Real parts throughout: a Zenoh session on loopback (or a router and `reel robot` processes),
the MuJoCo Panda stepped by the robot node, real recordings read back.
"""

from __future__ import annotations

import shutil
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from roboreel.cli.main import main as reel
from roboreel.control.policy import ConstantPolicy, Decision
from roboreel.control.robot_node import RobotNode, RobotNodeConfig
from roboreel.control.rollouts import RobotSetup, Rollouts
from roboreel.learn.data.align import align_episode
from roboreel.learn.data.observation import observation_frame
from roboreel.learn.data.spec import DatasetSpec
from roboreel.replay.actions import late_actions, missed_steps
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.index import episodes_in
from roboreel.schemas import codec
from roboreel.schemas.command import MISSED_STEP, Command, commander_key, hold
from roboreel.schemas.transport import Publishers, Subscriber, call, open_session
from tests.nodes import running_router, spawn

TASK = "pick_place_cube"
ROOT = Path(__file__).resolve().parents[1]


def _topics(path: Path) -> dict[str, str]:
    with EpisodeReader(path) as reader:
        return {t.topic: t.type_name for t in reader.topics()}


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> Path:
    """One default-speed scripted demonstration with a camera."""
    out = tmp_path_factory.mktemp("loop") / "demos"
    args = ["--task", TASK, "--device", "scripted", "--episodes", "1", "--out", str(out)]
    assert reel(["record", *args, "--cameras", "agentview", "--image-size", "32"]) == 0
    return next(iter(episodes_in(out)))


def test_default_speed_records_in_lock_step_without_late_or_missed_steps(demo):
    late, actions = late_actions(demo)
    assert actions > 200 and late == 0
    assert missed_steps(demo) == 0


def test_a_rollout_has_the_topics_and_types_of_a_demonstration_with_the_same_cameras(demo, tmp_path):
    setup = RobotSetup(TASK, cameras=("agentview",), image_size=32)
    with Rollouts(setup, ConstantPolicy()) as rollouts:
        rollout = rollouts.run(tmp_path, seed=3, max_steps=4)
    assert rollout.steps == 4 and not rollout.success
    demo_topics, rollout_topics = _topics(demo), _topics(rollout.path)
    demo_only = {"teleop/command"}  # the operator's device; a rollout has the policy's outputs instead
    occasional = {"panda/log"}  # lines only when something happened: a missed step, a clamped command
    assert {t: v for t, v in demo_topics.items() if t not in demo_only | occasional} | {
        "panda/policy_output": "roboreel.PolicyOutput"
    } == {t: v for t, v in rollout_topics.items() if t not in occasional}
    assert "panda/cameras/agentview/rgb/compressed" in rollout_topics


def test_the_robot_waits_for_its_commander_and_counts_a_missed_step_after_the_timeout():
    session = open_session()
    config = RobotNodeConfig(task=TASK, speed=0.0, command_timeout=0.3)
    robot = RobotNode(session, config)
    states, logs = [], []
    subscriptions = [
        Subscriber(session, "panda/sim_state", states.append),
        Subscriber(session, "panda/log", logs.append),
    ]
    publishers = Publishers(session)
    token = session.liveliness().declare_token(commander_key("panda", "test"))
    stop = threading.Event()
    thread = threading.Thread(target=robot.run, args=(stop,), daemon=True)
    try:
        thread.start()
        answered = 0
        deadline = time.monotonic() + 30
        while answered < 5:  # answer five observations, each once it is there
            assert time.monotonic() < deadline
            if states and states[-1].message.step == answered:
                stamp = states[-1].stamp_ns
                command = Command("ee_delta", np.array([0.0, 0, 0.002, 0, 0, 0]), -1.0)
                publishers.put("panda/command", command.to_action(stamp=stamp, obs_stamp=stamp, source="test"))
                answered += 1
            time.sleep(0.001)
        time.sleep(0.1)
        assert robot.stats.control_steps == 5 and robot.stats.missed_steps == 0, "one step per answer, no more"
        stamp = states[-1].stamp_ns
        publishers.put("panda/command", hold(stamp=stamp, obs_stamp=stamp, source="test"))
        time.sleep(0.1)
        assert robot.stats.control_steps == 6 and robot.stats.commands["hold"] == 1
        time.sleep(0.8)  # silent: the robot steps on after each timeout, holding its targets
        assert 2 <= robot.stats.missed_steps <= 3 and robot.stats.control_steps == 6 + robot.stats.missed_steps
        assert [log.message.name for log in logs] == [MISSED_STEP] * robot.stats.missed_steps
        token.undeclare()  # no commander: the robot free-runs, with nobody answering
        deadline = time.monotonic() + 10
        while robot.stats.control_steps <= 50 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert robot.stats.control_steps > 50 and robot.stats.missed_steps <= 4, "free-running misses no steps"
    finally:
        stop.set()
        thread.join(10)
        for sub in subscriptions:
            sub.close()
        publishers.close()
        robot.close()
        session.close()


def test_service_calls_between_steps_do_not_postpone_a_missed_step():
    """A commander that never answers, and a client asking the robot's ``info`` faster than the timeout (as a
    benchmark waiting for the commander does): the robot still misses a step per timeout instead of waiting forever,
    since the timeout runs from the observation, not from the last request."""
    session = open_session()
    robot = RobotNode(session, RobotNodeConfig(task=TASK, speed=0.0, command_timeout=0.3))
    token = session.liveliness().declare_token(commander_key("panda", "silent"))
    stop = threading.Event()
    thread = threading.Thread(target=robot.run, args=(stop,), daemon=True)
    try:
        thread.start()
        call(session, "panda/service/info", b"{}", timeout=30)  # the robot is up
        began = robot.stats.missed_steps
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:
            call(session, "panda/service/info", b"{}", timeout=5)
            time.sleep(0.05)
        assert robot.stats.missed_steps - began >= 3, "about one missed step per 0.3 s timeout"
    finally:
        token.undeclare()
        stop.set()
        thread.join(10)
        robot.close()
        session.close()


class _Witnessing:
    """A constant policy that keeps the frame of every observation it was given."""

    def __init__(self, spec: DatasetSpec) -> None:
        self.spec, self.frames = spec, []
        self.inner = ConstantPolicy(values=np.array([0.004, 0.0, -0.003, 0, 0, 0]))

    def reset(self, language: str = "") -> None:
        self.language = language

    def act(self, observation) -> Decision:
        stamp = codec.message_time_ns(observation["sim_state"])
        self.frames.append((stamp, observation_frame(self.spec, observation)))
        return self.inner.act(observation)


def test_what_a_policy_node_sees_is_what_training_aligns_from_the_episode(tmp_path):
    keys = ("joint_pos", "gripper", "ee_pos", "ee_quat", "objects", "objects_rel")
    spec = DatasetSpec(str(tmp_path), obs_keys=keys, cameras=("agentview",), image_size=24)
    policy = _Witnessing(spec)
    with Rollouts(RobotSetup(TASK, cameras=("agentview",), image_size=32), policy) as rollouts:
        rollout = rollouts.run(tmp_path, seed=1, max_steps=12)
    assert policy.language == "put the cube on the plate" or policy.language  # the task's instruction
    aligned = align_episode(rollout.path, spec)
    row_of = {int(s): i for i, s in enumerate(aligned["stamps"])}
    seen = [(stamp, frame) for stamp, frame in policy.frames if stamp in row_of]
    assert len(seen) == 12, "every applied action answers an observation the policy saw"
    for stamp, frame in seen:
        for key, value in frame.items():
            np.testing.assert_allclose(
                value, aligned[key][row_of[stamp]], atol=1e-6 if "obs" in key else 0, err_msg=key
            )
    rel = aligned["obs/objects_rel"][0].reshape(-1, 3)
    assert np.linalg.norm(rel, axis=1).min() > 0.05, "objects are seen from the hand, not where they are"


def _wait_for_robot(router: str) -> None:
    """Until the robot process answers (importing and building its scene takes seconds, more under load)."""
    session = open_session(connect=[router])
    try:
        call(session, "panda/service/info", b"{}", timeout=120)
    finally:
        session.close()


def _actions(path: Path) -> np.ndarray:
    with EpisodeReader(path) as reader:
        return np.array([[*m.message.values, m.message.gripper] for m in reader.messages("panda/action")])


def _tiny_bc_rnn(data: Path, run: Path) -> Path:
    """A BC-RNN trained a few steps on ``data`` (joint positions and the TCP: what the known episodes hold)."""
    settings = [f"data={data}", f"out={run}", "optim.steps=20", "optim.batch_size=8", "model.rnn_hidden=16",
                "data.history=3", "data.obs_keys=[joint_pos, ee_pos]", "data.val_fraction=0"]  # fmt: skip
    overrides = [a for setting in settings for a in ("--set", setting)]
    assert reel(["train", "--config", str(ROOT / "learn/configs/bc_rnn_lowdim.yaml"), *overrides]) == 0
    return run


def test_one_checkpoint_acts_the_same_in_process_and_against_a_separate_robot_process(dataset_dir, tmp_path):
    from roboreel.learn.evaluate import evaluate

    run = _tiny_bc_rnn(dataset_dir, tmp_path / "run")
    remote_run = tmp_path / "remote-run"
    shutil.copytree(run, remote_run)
    local = evaluate(run, TASK, seeds=(0,), episodes=2, max_steps=25)
    with running_router(tmp_path) as router:
        robot = spawn("robot", "--task", TASK, "--router", router, "--speed", "0", log=tmp_path / "robot.log")
        try:
            _wait_for_robot(router)
            remote = evaluate(remote_run, TASK, seeds=(0,), episodes=2, max_steps=25, remote=True, router=router)
        finally:
            robot.terminate()
            robot.wait(10)
    for here, there in zip(local.per_seed[0].paths, remote.per_seed[0].paths, strict=True):
        a, b = _actions(here), _actions(there)
        assert a.shape == b.shape == (25, 7)
        np.testing.assert_allclose(a, b, atol=1e-6)
        assert missed_steps(there) == 0 and late_actions(there)[0] == 0


def test_a_suite_is_evaluated_task_by_task_into_one_table(dataset_dir, tmp_path, capsys):
    import json

    from roboreel.control.tasks.builtin import SUITES

    run = _tiny_bc_rnn(dataset_dir, tmp_path / "run")
    capsys.readouterr()
    args = ["eval", str(run), "--task", "suite_object", "--episodes", "1", "--seeds", "0", "--max-steps", "2"]
    assert reel([*args, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert [t["task"] for t in result["tasks"]] == SUITES["suite_object"]
    for task in SUITES["suite_object"]:
        assert len(episodes_in(run / "eval" / task / "seed-0")) == 1
    table = (run / "eval" / "suite_object.md").read_text()
    assert all(task in table for task in SUITES["suite_object"]) and "mean over tasks" in table


class _Failing(ConstantPolicy):
    def act(self, observation) -> Decision:
        raise ValueError("no such camera")


def test_a_policy_that_cannot_answer_is_a_clear_error_not_a_silent_rollout(tmp_path):
    from roboreel.control.policy import PolicyError

    with Rollouts(RobotSetup(TASK), _Failing()) as rollouts, pytest.raises(PolicyError, match="no such camera"):
        rollouts.run(tmp_path, seed=0, max_steps=2)
