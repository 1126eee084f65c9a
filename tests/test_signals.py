"""SIGTERM is a stop, not a kill (issue 14, fault 6): each long-running command, sent a signal mid-work from another
process, closes what it has open, prints its summary and exits 0; a second signal exits at once.

systemd, ``docker stop``, Slurm and Kubernetes stop a process with SIGTERM; a terminal with SIGINT or SIGHUP.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from safetensors.torch import load_file

from roboreel.cli.main import main as reel
from roboreel.cli.stopping import stop_on_signals
from roboreel.learn.config import TrainConfig
from roboreel.learn.train import train
from roboreel.replay.check import check_episode
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.index import episodes_in
from roboreel.schemas.transport import Subscriber, open_session
from tests.nodes import running_router, spawn
from tests.test_datasets import write_known_episode

ROOT = Path(__file__).resolve().parents[1]
TASK = "pick_place_cube"


@pytest.fixture
def router(tmp_path):
    with running_router(tmp_path) as endpoint:
        yield endpoint


def _wait_until(ready: Callable[[], bool], proc: subprocess.Popen, log: Path, timeout: float = 90) -> None:
    """Poll ``ready`` while ``proc`` runs (its log is the failure's message)."""
    deadline = time.monotonic() + timeout
    while not ready():
        assert proc.poll() is None, f"exited {proc.returncode} before it was ready:\n{log.read_text()}"
        assert time.monotonic() < deadline, f"not ready after {timeout} s:\n{log.read_text()}"
        time.sleep(0.1)


def _logged(log: Path, text: str) -> Callable[[], bool]:
    return lambda: text in log.read_text()


def _stopped(proc: subprocess.Popen, log: Path, sig: signal.Signals = signal.SIGTERM) -> str:
    """Send ``sig``, wait for the process to end; its output (asserting it exited 0, a requested stop)."""
    proc.send_signal(sig)
    try:
        proc.wait(60)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError(f"still running 60 s after {sig.name}:\n{log.read_text()}") from None
    output = log.read_text()
    assert proc.returncode == 0, f"exit {proc.returncode} after {sig.name}:\n{output}"
    return output


def _outcome(path: Path) -> tuple[str, str]:
    with EpisodeReader(path) as episode:
        reason = next(episode.messages(["episode/outcome"])).message.reason
        return episode.metadata.outcome, reason


def test_record_sent_sigterm_mid_episode_closes_it_as_unknown_and_leaves_no_part(tmp_path):
    out, log = tmp_path / "demos", tmp_path / "record.log"
    # in real time (--speed 1) the expert's episode takes seconds: the signal comes in the middle of the first
    proc = spawn("record", "--task", TASK, "--device", "scripted", "--episodes", "3", "--out", str(out),
                 "--speed", "1", log=log)  # fmt: skip
    _wait_until(lambda: any(out.glob("*.mcap.part")), proc, log)
    time.sleep(1.0)
    output = _stopped(proc, log)
    assert not list(out.glob("*.part")), "the interrupted episode was closed"
    (episode,) = episodes_in(out)
    assert check_episode(episode) == []
    assert _outcome(episode) == ("unknown", "stopped by SIGTERM")
    assert "unknown after" in output and "stopped by SIGTERM" in output
    assert "recording" in output and "episodes" in output, "the summary is printed"
    assert subprocess.run([sys.executable, "-m", "roboreel.cli.main", "log", "check", str(episode)]).returncode == 0


def test_a_remote_recording_and_its_robot_node_stop_on_sigterm_with_their_summaries(tmp_path, router):
    robot_log, record_log, out = tmp_path / "robot.log", tmp_path / "record.log", tmp_path / "demos"
    robot = spawn("robot", "--task", TASK, "--router", router, "--speed", "1", log=robot_log)
    try:
        _wait_until(_logged(robot_log, "running"), robot, robot_log)
        record = spawn("record", "--robot-remote", "--router", router, "--task", TASK, "--device", "scripted",
                       "--episodes", "2", "--out", str(out), log=record_log)  # fmt: skip
        _wait_until(lambda: any(out.glob("*.mcap.part")), record, record_log)
        time.sleep(0.5)
        assert "stopped by SIGTERM" in _stopped(record, record_log)
        assert not list(out.glob("*.part")) and all(check_episode(p) == [] for p in episodes_in(out))
        assert [_outcome(p)[0] for p in episodes_in(out)] == ["unknown"]
        output = _stopped(robot, robot_log)
        assert "control steps" in output, "the robot node's summary is printed"
    finally:
        if robot.poll() is None:
            robot.kill()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP], ids=lambda s: s.name)
def test_a_router_stops_on_each_signal(tmp_path, sig):
    log = tmp_path / "router.log"
    proc = spawn("router", "--listen", "tcp/127.0.0.1:0", log=log)
    _wait_until(_logged(log, "router listening"), proc, log)
    assert f"stopped (stopped by {sig.name})" in _stopped(proc, log, sig)


def test_a_policy_node_stops_on_sigterm_with_its_summary(tmp_path, router):
    log = tmp_path / "policy.log"
    proc = spawn("policy", "zero", "--router", router, log=log)
    _wait_until(_logged(log, "commanding"), proc, log)
    output = _stopped(proc, log)
    assert "policy zero" in output and "answered" in output


def test_a_looping_replay_stops_on_sigterm_with_its_summary(tmp_path, router):
    episode = write_known_episode(tmp_path, "ep0")
    log = tmp_path / "replay.log"
    session = open_session(connect=[router])
    got: list = []
    subscriber = Subscriber(session, "panda/joint_states", got.append)
    try:
        proc = spawn("replay", str(episode), "--loop", "--router", router, log=log)
        _wait_until(lambda: len(got) > 5, proc, log)
        output = _stopped(proc, log)
    finally:
        subscriber.close()
        session.close()
    assert "replayed" in output and "replay stopped by SIGTERM" in output


def test_a_served_view_stops_on_sigterm(tmp_path):
    episode = write_known_episode(tmp_path, "ep0")
    log = tmp_path / "view.log"
    proc = spawn("view", str(episode), "--serve", log=log)
    _wait_until(_logged(log, "serving the web viewer"), proc, log)
    assert "stopped serving: stopped by SIGTERM" in _stopped(proc, log)


LOWDIM = ROOT / "learn/configs/bc_rnn_lowdim.yaml"


def _settings(dataset_dir: Path, out: Path, steps: int) -> list[str]:
    """A tiny BC-RNN, logged every step, checkpointed only at its end (or where it is stopped)."""
    return [f"data={dataset_dir}", f"out={out}", "data.obs_keys=[joint_pos, ee_pos]", "model.rnn_hidden=8",
            "data.history=2", "optim.batch_size=8", f"optim.steps={steps}", "log_every=1",
            "checkpoint_every=100000"]  # fmt: skip


def _train_args(dataset_dir: Path, out: Path, steps: int) -> list[str]:
    return ["train", "--config", str(LOWDIM), *(a for s in _settings(dataset_dir, out, steps) for a in ("--set", s))]


def test_training_sent_sigterm_checkpoints_and_resumes_to_the_same_step_count(dataset_dir, tmp_path, capsys):
    out, log, steps = tmp_path / "run", tmp_path / "train.log", 400
    proc = spawn(*_train_args(dataset_dir, out, steps), log=log)
    _wait_until(lambda: (out / "loss.csv").exists() and len((out / "loss.csv").read_text().splitlines()) > 3, proc, log)
    output = _stopped(proc, log)
    stopped_at = int((out / "latest").read_text().strip().removeprefix("step-"))
    assert 0 < stopped_at < steps, "it stopped mid-run, checkpointed where it stopped"
    assert f"stopped by SIGTERM at step {stopped_at} of {steps}" in " ".join(output.split())
    checkpoint = out / "checkpoints" / f"step-{stopped_at}"
    moments = load_file(checkpoint / "optimizer.safetensors")
    assert any(name.endswith("exp_avg") for name in moments), "AdamW's state is in the checkpoint"
    assert reel([*_train_args(dataset_dir, out, steps), "--resume"]) == 0
    assert (out / "latest").read_text().strip() == f"step-{steps}"
    assert f"{steps:,}" in capsys.readouterr().out, "the resumed run ends at the uninterrupted run's step count"


def test_a_resumed_run_takes_the_learning_rates_and_moments_an_uninterrupted_run_takes(dataset_dir, tmp_path):
    def config(out: Path) -> TrainConfig:
        return TrainConfig.load(LOWDIM, _settings(dataset_dir, out, 30))

    whole = train(config(tmp_path / "whole"))
    stop = threading.Event()  # set by the progress callback: a stop after step 12
    halted = train(config(tmp_path / "run"), progress=lambda step, _loss: step == 12 and stop.set(), stop=stop)
    assert halted.stopped and halted.steps == 12 and halted.checkpoint.name == "step-12"
    layout = json.loads((halted.checkpoint / "optimizer.json").read_text())
    assert {entry["step"]["tensor"] for entry in layout["state"].values()}, "the step counts are tensors"
    assert all(float(t) == 12 for n, t in load_file(halted.checkpoint / "optimizer.safetensors").items()
               if n.endswith(".step"))  # fmt: skip
    resumed = train(config(tmp_path / "run"), resume=True)
    assert resumed.steps == whole.steps == 30 and not resumed.stopped

    def rates(run: Path) -> dict[int, str]:
        rows = (run / "loss.csv").read_text().splitlines()[1:]
        return {int(r.split(",")[0]): r.split(",")[3] for r in rows}

    assert rates(tmp_path / "run") == rates(tmp_path / "whole"), "the schedule goes on where it stopped"


def test_evaluation_sent_sigterm_finishes_the_rollout_under_way_and_reports_those_done(dataset_dir, tmp_path):
    run, log = tmp_path / "run", tmp_path / "eval.log"
    assert reel(_train_args(dataset_dir, run, 5)) == 0
    proc = spawn("eval", str(run), "--task", TASK, "--episodes", "50", "--seeds", "0", "--max-steps", "20", log=log)
    rollouts = run / "eval" / TASK / "seed-0"
    _wait_until(lambda: len(episodes_in(rollouts)) >= 1, proc, log)
    output = _stopped(proc, log)
    done = episodes_in(rollouts)
    assert 1 <= len(done) < 50 and not list(rollouts.glob("*.part"))
    assert all(check_episode(p) == [] for p in done)
    assert "stopped by SIGTERM" in output and f"0/{len(done)}" in output, "the table counts the rollouts done"


SLOW_SHUTDOWN = """
import sys, time
from roboreel.cli.stopping import stop_on_signals
with stop_on_signals(graceful=True) as stop:
    print("ready", flush=True)
    stop.wait()
    print(stop.reason, flush=True)
    time.sleep(60)  # a shutdown that hangs
"""


def test_a_second_signal_during_the_shutdown_exits_at_once(tmp_path):
    log = tmp_path / "slow.log"
    proc = subprocess.Popen([sys.executable, "-c", SLOW_SHUTDOWN], stdout=log.open("w"), stderr=subprocess.STDOUT)
    _wait_until(_logged(log, "ready"), proc, log)
    proc.send_signal(signal.SIGTERM)
    _wait_until(_logged(log, "stopped by SIGTERM"), proc, log)
    began = time.monotonic()
    proc.send_signal(signal.SIGINT)
    assert proc.wait(10) == 128 + signal.SIGINT and time.monotonic() - began < 5
    assert "SIGINT again: exiting now" in log.read_text()


def test_a_command_without_a_graceful_stop_unwinds_as_for_ctrl_c_and_the_handlers_are_restored():
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt) as raised, stop_on_signals(graceful=False):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
    assert raised.value.signal == signal.SIGTERM and str(raised.value) == "stopped by SIGTERM"
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_forked_child_gets_the_default_handlers_back():
    with stop_on_signals(graceful=True):
        pid = os.fork()
        if pid == 0:  # a DataLoader worker, say: its signals are not the command's
            ok = signal.getsignal(signal.SIGTERM) is signal.SIG_DFL and signal.set_wakeup_fd(-1) == -1
            os._exit(0 if ok else 1)
        _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
