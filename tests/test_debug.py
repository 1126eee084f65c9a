"""``reel debug``: exact re-simulation, a policy against the recorded steps, branching, the stepper."""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np
import pytest

from roboreel.cli.main import main as reel
from roboreel.control.debugger.against_policy import compare_policy
from roboreel.control.debugger.branch import branch
from roboreel.control.debugger.recorded import NotResimulable, load_run
from roboreel.control.debugger.resim import resimulate
from roboreel.control.policy import ConstantPolicy, load_policy
from roboreel.recorder.synthetic import SyntheticSpec, write_synthetic_episode
from roboreel.replay.check import check_episode
from roboreel.replay.debugger.stepper import Stepper
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.index import episodes_in
from roboreel.schemas import codec


@pytest.fixture(scope="module")
def episode(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("debug") / "demos"
    args = ["--task", "pick_place_cube", "--device", "scripted", "--episodes", "1", "--out", str(out), "--speed", "8"]
    assert reel(["record", *args]) == 0
    return next(iter(episodes_in(out)))


def test_resimulating_a_sim_episode_diverges_by_exactly_zero(episode, capsys):
    with EpisodeReader(episode) as r:
        stamps = [codec.to_ns(m.message.timestamp) for m in r.messages("panda/sim_state")]
    assert np.all(np.diff(stamps) > 0), "one simulator state per stamp"
    run = load_run(episode)
    assert sum(len(s.actions) for s in run.steps) > 200
    result = resimulate(run)
    assert len(result.steps) == len(run.steps) - 1
    assert result.max_divergence == 0.0 and max(s.joints_rad for s in result.steps) == 0.0
    assert reel(["debug", str(episode), "--resim", "--tolerance", "0"]) == 0
    assert capsys.readouterr().out.strip().endswith("max_divergence 0")


def test_a_changed_action_shows_as_divergence_and_fails_the_tolerance(episode, capsys):
    run = load_run(episode)
    step = next(i for i, s in enumerate(run.steps) if s.actions and i > 20)
    action = run.steps[step].actions[0]
    action.values[2] += 0.01  # one centimetre more downwards... or upwards: any change must show
    result = resimulate(run)
    assert all(s.metres == 0.0 for s in result.steps[: step - 1])
    assert result.max_divergence > 1e-4 and result.worst.step > step
    assert reel(["debug", str(episode), "--resim", "--tolerance", "-1"]) == 1  # exit 1 above the tolerance


def test_a_policy_is_compared_with_every_recorded_action(episode, tmp_path, capsys):
    run = load_run(episode)
    rows = compare_policy(run, ConstantPolicy())
    recorded = [s.actions[-1] for s in run.steps if s.actions]
    assert len(rows) == len(recorded)
    for row, action in zip(rows, recorded, strict=True):
        np.testing.assert_array_equal(row.recorded, [*action.values, action.gripper])
        np.testing.assert_array_equal(row.predicted, [0, 0, 0, 0, 0, 0, -1])
        assert row.error == pytest.approx(np.linalg.norm(row.recorded - row.predicted))
    rrd = tmp_path / "policy.rrd"
    assert reel(["debug", str(episode), "--policy", "zero", "--rrd", str(rrd)]) == 0
    printed = capsys.readouterr().out
    assert "mean_error" in printed and rrd.stat().st_size > 0


def test_a_branch_starts_from_the_parents_exact_state_and_is_a_valid_episode(episode, tmp_path):
    run = load_run(episode)
    step = 40
    result = branch(run, step, load_policy("constant:0,0,0.01,0,0,0,-1"), tmp_path, policy_name="up", max_steps=15)
    assert result.steps == 15 and not result.success
    assert check_episode(result.path) == []
    with EpisodeReader(result.path) as r:
        meta = r.metadata
        first = next(r.messages("panda/sim_state")).message
        tcp = [m.message.pose.position.z for m in r.messages("panda/ee_pose")]
        actions = [m.message for m in r.messages("panda/action")]
    assert meta.source == "policy" and meta.outcome == "failure"
    assert meta.parent_episode_id == run.metadata.episode_id and meta.extra["branch_step"] == str(step)
    assert codec.to_ns(first.timestamp) == run.steps[step].stamp
    np.testing.assert_array_equal(codec.array(first.extra["mujoco_integration"]), run.steps[step].state.mujoco)
    assert len(actions) == 15 and tcp[-1] > tcp[0] + 0.005  # the constant upward policy moved the hand up


def test_the_stepper_moves_and_prints_decoded_messages(episode):
    out = io.StringIO()
    with EpisodeReader(episode) as reader:
        stepper = Stepper(reader)
        stepper.run(["n 2", "t panda/sim_state", "p", "bogus", "j 999999", "s 0", "q", "n"], out)
        last = len(stepper.records) - 1
    text = out.getvalue()
    assert "[2/" in text and "panda/sim_state  (roboreel.SimState)" in text
    assert "bytes>" in text, "the simulator state's tensors are shown by size"
    assert "unknown command 'bogus'" in text
    headers = re.findall(r"^\[(\d+)/\d+\]", text, flags=re.M)
    assert headers[-2:] == [str(last), "0"] and len(headers) == 6  # j to the end, s 0 back; "q" ended it before "n"


def test_an_episode_without_simulator_state_is_a_clear_error(tmp_path, capsys):
    path = write_synthetic_episode(tmp_path, "synthetic", SyntheticSpec(duration_s=0.5, image_size=0))
    with pytest.raises(NotResimulable, match="no MuJoCo integration state"):
        load_run(path)
    assert reel(["debug", str(path), "--resim"]) == 2
    assert f"{path}: panda/sim_state" in capsys.readouterr().err.replace("\n", "")
    assert reel(["debug", str(path), "--policy", "ckpt/model"]) == 2


def test_unknown_policies_say_what_is_available():
    with pytest.raises(ValueError, match="is not a directory"):
        load_policy("runs/bc/checkpoint")
    with pytest.raises(ValueError, match="takes 6 values and a gripper"):
        load_policy("constant:1,2")
