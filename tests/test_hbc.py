"""HBC on given segments: steps labelled from a skills sidecar, the planner and the subgoal-conditioned BC-RNN
trained together, acting with the skill and subgoal reported, and a checkpoint that acts the same after loading."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from roboreel.cli.main import main as reel
from roboreel.learn.acting import load_actor
from roboreel.learn.algos.hbc.actor import PlanningActor
from roboreel.learn.config import TrainConfig
from roboreel.learn.data.align import DatasetError, align_episode
from roboreel.learn.data.dataset import build_datasets
from roboreel.learn.data.skills import skill_labels
from roboreel.learn.errors import ConfigError
from roboreel.learn.train import train
from roboreel.replay.index import episodes_in
from roboreel.schemas import skills

OBS = ["gripper", "ee_pos", "objects_rel"]


def config(demos: Path, out: Path, **data) -> TrainConfig:
    return TrainConfig.from_dict({
        "algo": "hbc",
        "data": {"episodes": str(demos), "obs_keys": OBS, "history": 3, "val_fraction": 0.0, "skills": "expert",
                 **data},
        "model": {"rnn_hidden": 32, "rnn_layers": 1, "hidden": [], "planner_hidden": [32], "modes": 2},
        "optim": {"steps": 30, "batch_size": 32}, "out": str(out), "cache": str(out.parent / "cache"),
        "checkpoint_every": 30, "log_every": 10,
    })  # fmt: skip


def test_a_step_belongs_to_its_segment_and_its_subgoal_lies_ahead_within_it(tmp_path):
    episode = tmp_path / "ep.mcap"
    stamps = np.arange(100, dtype=np.int64) * 50
    segments = [skills.Segment(0, 2000, 3), skills.Segment(2000, 3000, 1), skills.Segment(3000, 4950, 3)]
    skills.write_segments(skills.sidecar_path(episode, "found"), "ep", segments)
    skill, subgoal = skill_labels(episode, stamps, "found", horizon=30)
    assert skill.tolist() == [3] * 40 + [1] * 20 + [3] * 40
    assert subgoal[0] == 30 and subgoal[39] == 39, "within the segment: steps 0..39"
    assert subgoal[40] == 59 and subgoal[59] == 59 and subgoal[60] == 90 and subgoal[99] == 99
    with pytest.raises(DatasetError, match=r"ep\.skills-other\.mcap.*reel discover"):
        skill_labels(episode, stamps, "other", horizon=30)


def test_hbc_learns_from_the_experts_phases_and_acts_with_its_skills(kitchen_demos, tmp_path, capsys):
    cfg = config(kitchen_demos, tmp_path / "run")
    train_set, _, _ = build_datasets(cfg.data, cfg.cache_dir)
    assert train_set.skills == 5, "the kitchen plan's five steps"
    batch = train_set.__getitems__(list(range(0, len(train_set), 7)))
    assert batch["subgoal"].shape[1] == sum(batch[f"obs/{k}"].shape[-1] for k in OBS)
    result = train(cfg)
    actor = load_actor(result.out)
    assert isinstance(actor, PlanningActor)
    arrays = align_episode(episodes_in(kitchen_demos)[0], cfg.data)
    frames = [{f"obs/{k}": arrays[f"obs/{k}"][t] for k in OBS} for t in range(0, 200, 4)]
    actor.reset()
    steps = [actor.act(f) for f in frames]
    assert all(0 <= s.skill_index < 5 for s in steps) and steps[0].subgoal.shape == (batch["subgoal"].shape[1],)
    plans = [s.skill_index for s in steps]
    assert all(plans[i] == plans[i - i % 5] for i in range(len(plans))), "a plan is held for meta_every steps"
    assert reel(["debug", str(episodes_in(kitchen_demos)[0]), "--policy", str(result.out)]) == 0
    header = next(line for line in capsys.readouterr().out.splitlines() if "recorded" in line and "policy" in line)
    assert header.split("┃")[-2].strip() == "skill", "reel debug --policy shows the skill that answered"
    again = load_actor(result.checkpoint)  # through safetensors: the same actions
    again.reset()
    for frame, step in zip(frames, steps, strict=True):
        replay = again.act(frame)
        np.testing.assert_array_equal(replay.action, step.action)
        assert replay.skill_index == step.skill_index


def test_the_planner_picks_only_skills_the_run_has(kitchen_demos, tmp_path):
    cfg = config(kitchen_demos, tmp_path / "run")
    result = train(cfg)
    model = load_actor(result.out).checkpoint.model
    batch = {f"obs/{k}": torch.randn(256, 3, n) * 10 for k, n in model.encoder.low_dims.items()}
    plan = model.plan(batch)
    assert int(plan.skill.max()) < 5 and plan.subgoal.shape == (256, model.subgoal_dim)
    assert model.seen.seen.all(), "the kitchen's five phases are all trained on"


def test_hbc_without_segments_says_which_setting(kitchen_demos, tmp_path):
    with pytest.raises(ConfigError, match=r"data\.skills"):
        train(config(kitchen_demos, tmp_path / "run", skills=""))
    with pytest.raises(DatasetError, match=r"skills-nothing\.mcap"):
        train(config(kitchen_demos, tmp_path / "run", skills="nothing"))
    assert not (tmp_path / "run").exists(), "a failed run leaves no folder"


def test_a_kitchen_demonstration_shows_the_stove_knob_turned_on_and_off(kitchen_demos, tmp_path):
    """Without the knob's angle no low-dimensional policy can tell whether the stove is on: the robot publishes
    every articulation's joint with the part's pose."""
    spec = config(kitchen_demos, tmp_path / "run", obs_keys=["articulations"]).data
    knob = align_episode(episodes_in(kitchen_demos)[0], spec)["obs/articulations"][:, 0]
    assert knob[0] == 0.0 and knob.max() >= 0.5 and knob[-1] <= 0.1, "TurnOn from 0.5 rad, TurnOff up to 0.1"
