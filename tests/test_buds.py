"""BUDS: per-skill goal-conditioned policies and a conditional-VAE meta-controller trained on a discovery run's
segments, acting with the skill and omega reported, never with a skill the run lacks, and the same after loading."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from roboreel.cli.main import main as reel
from roboreel.control.tasks.registry import get_task
from roboreel.learn.acting import load_actor
from roboreel.learn.algos.buds.model import BUDSPolicy
from roboreel.learn.algos.hbc.actor import PlanningActor
from roboreel.learn.config import TrainConfig
from roboreel.learn.data.align import align_episode
from roboreel.learn.errors import ConfigError
from roboreel.learn.train import train
from roboreel.replay.index import episodes_in
from roboreel.schemas import skills

OBS = ["gripper", "ee_pos", "objects_rel"]
CONFIG = Path(__file__).resolve().parents[1] / "learn" / "configs" / "buds_kitchen.yaml"


def config(demos: Path | list[str], out: Path, source: str, **model) -> TrainConfig:
    return TrainConfig.from_dict({
        "algo": "buds",
        "data": {"episodes": demos if isinstance(demos, list) else str(demos), "obs_keys": OBS, "history": 3,
                 "val_fraction": 0.0, "skills": source},
        "model": {"rnn_hidden": 16, "rnn_layers": 1, "hidden": [], "modes": 2, "goal_hidden": [16],
                  "goal_latent": 8, "meta_hidden": [32], "meta_latent": 4, **model},
        "optim": {"steps": 20, "batch_size": 32}, "out": str(out), "cache": str(out.parent / "cache"),
        "checkpoint_every": 20, "log_every": 10,
    })  # fmt: skip


def frames_of(demos: Path, cfg: TrainConfig) -> list[dict[str, np.ndarray]]:
    arrays = align_episode(episodes_in(demos)[0], cfg.data)
    return [{f"obs/{k}": arrays[f"obs/{k}"][t] for k in OBS} for t in range(0, 300, 3)]


def relabelled(demos: Path, source: str, kept: set[int]) -> None:
    """A discovery-like run ``source`` from the expert's phases, with skill 1 left out (its steps go to skill 3), so
    the run has skills {0, 2, 3, 4} and its planner a logit for skill 1 too."""
    for episode in episodes_in(demos):
        segments = skills.read_segments(skills.sidecar_path(episode, skills.EXPERT))
        moved = [skills.Segment(s.start_ns, s.end_ns, s.skill_index if s.skill_index in kept else 3) for s in segments]
        skills.write_segments(skills.sidecar_path(episode, source), episode.stem, moved)


def test_buds_trains_a_policy_per_skill_and_acts_the_same_after_loading(kitchen_demos, tmp_path, capsys):
    relabelled(kitchen_demos, "test-found", kept={0, 2, 3, 4})
    cfg = config(kitchen_demos, tmp_path / "run", "test-found")
    result = train(cfg)
    actor = load_actor(result.out)
    assert isinstance(actor, PlanningActor) and isinstance(actor.checkpoint.model, BUDSPolicy)
    model = actor.checkpoint.model
    assert len(model.skills) == 5 and model.seen.seen.tolist() == [True, False, True, True, True]
    trained = {k: model.skills[k].head.state_dict() for k in (0, 1)}
    assert any(not torch.equal(a, b) for a, b in zip(trained[0].values(), trained[1].values(), strict=True)), (
        "each skill has a policy of its own"
    )
    frames = frames_of(kitchen_demos, cfg)
    actor.reset()
    steps = [actor.act(f) for f in frames]
    assert {s.skill_index for s in steps} <= {0, 2, 3, 4} and steps[0].subgoal.shape == (8,), "omega is reported"
    plans = [s.skill_index for s in steps]
    assert all(plans[i] == plans[i - i % 5] for i in range(len(plans))), "the controller picks at 4 Hz (every 5)"
    actor.reset()
    assert [actor.act(f).skill_index for f in frames] == plans, "z is drawn from the actor's generator, reseeded"
    again = load_actor(result.checkpoint)  # through safetensors
    again.reset()
    for frame, step in zip(frames, steps, strict=True):
        replay = again.act(frame)
        np.testing.assert_array_equal(replay.action, step.action)
        np.testing.assert_array_equal(replay.subgoal, step.subgoal)
        assert replay.skill_index == step.skill_index
    assert reel(["debug", str(episodes_in(kitchen_demos)[0]), "--policy", str(result.out)]) == 0
    header = next(line for line in capsys.readouterr().out.splitlines() if "┃" in line and "recorded" in line)
    assert header.split("┃")[-2].strip() == "skill"


def test_the_meta_controller_never_selects_a_skill_the_run_does_not_have(kitchen_demos, tmp_path):
    relabelled(kitchen_demos, "test-gap", kept={0, 2, 3, 4})
    result = train(config(kitchen_demos, tmp_path / "run", "test-gap"))
    model = load_actor(result.out).checkpoint.model
    with torch.no_grad():  # the controller made to prefer the missing skill as much as it can
        model.metas[0].skill_head.bias[1] = 1e6
    batch = {f"obs/{k}": torch.randn(512, 3, n) * 10 for k, n in model.metas[0].encoder.low_dims.items()}
    plan = model.plan(batch, torch.Generator().manual_seed(1))
    assert 1 not in plan.skill.tolist() and set(plan.skill.tolist()) <= {0, 2, 3, 4}
    assert plan.subgoal.shape == (512, 8)


def test_the_skill_is_classified_from_the_observation_and_only_its_omega_drawn(kitchen_demos, tmp_path):
    """A z drawn from the prior changes omega, never the skill: decoded from z (which the posterior fills with the
    skill), the pick was a draw among the skills, and LOTUS's earlier tasks reached for later tasks' skills."""
    result = train(config(kitchen_demos, tmp_path / "run", skills.EXPERT))
    model = load_actor(result.out).checkpoint.model
    batch = {f"obs/{k}": torch.randn(256, 3, n) for k, n in model.metas[0].encoder.low_dims.items()}
    plans = [model.plan(batch, torch.Generator().manual_seed(seed)) for seed in range(4)]
    for plan in plans[1:]:
        assert torch.equal(plan.skill, plans[0].skill), "the same skill whatever z is drawn"
        assert not torch.allclose(plan.subgoal, plans[0].subgoal), "omega drawn with z"
    meta = model.metas[0]
    logits = meta.logits(meta.observation(batch))
    assert torch.equal(plans[0].skill, logits.masked_fill(~model.seen.seen, float("-inf")).argmax(-1))
    assert len(plans[0].skill.unique()) > 1, "the skill depends on the observation"


def test_buds_without_segments_says_which_setting(kitchen_demos, tmp_path):
    with pytest.raises(ConfigError, match=r"data\.skills"):
        train(config(kitchen_demos, tmp_path / "run", ""))


def test_reel_eval_reads_a_hierarchical_rollout_skill_by_skill(kitchen_demos, tmp_path, capsys):
    result = train(config(kitchen_demos, tmp_path / "run", skills.EXPERT))
    capsys.readouterr()
    args = [str(result.out), "--task", "kitchen", "--episodes", "2", "--seeds", "0", "--max-steps", "40"]
    assert reel(["eval", *args, "--json"]) == 0
    seed = json.loads(capsys.readouterr().out)["per_seed"][0]
    runs = seed["skills"]
    assert seed["reasons"] == ["ran out of steps (40) with In(butter_1, pot_1), On(pot_1, main_table_serving_region) "
                               "unmet"] * 2, "what of the goal a rollout left undone"  # fmt: skip
    assert len(runs) == 2 and all(run and all(0 <= k < 5 for k in run) for run in runs)
    assert all(a != b for run in runs for a, b in itertools.pairwise(run)), "each stretch of a skill once"
    assert reel(["eval", *args]) == 0
    out = capsys.readouterr().out
    assert "skill by skill, over 2 rollouts" in out and "why the failed rollouts failed" in out
    first = runs[0][0]
    below = out[out.index("skill by skill") :].splitlines()
    row = next(line for line in below if line.startswith("│") and line.split("│")[1].strip() == str(first))
    assert row.split("│")[2].strip() == str(sum(first in run for run in runs)), "rollouts that ran the skill"


def test_multitask_buds_keeps_a_meta_controller_per_task_and_shares_the_skills(tmp_path, capsys):
    """Train(Multi): two kitchen goals' demonstrations, skills discovered over both and shared, each task's
    meta-controller trained on its own; acting, the task's instruction picks its controller."""
    folders = []
    for task in ("suite_kitchen/cook_l1", "suite_kitchen/plate_l2"):
        out = tmp_path / task.split("/")[1]
        assert reel(["record", "--task", task, "--device", "scripted", "--episodes", "1", "--out", str(out)]) == 0
        folders.append(str(out))
    capsys.readouterr()
    assert reel(["discover", *folders, "--config", str(CONFIG), "--json"]) == 0
    found = json.loads(capsys.readouterr().out)
    assert len(found["demonstrations"]) == 2, "one partition over both directories"
    cfg = config(folders, tmp_path / "run", found["run_id"])
    actor = load_actor(train(cfg).out)
    model = actor.checkpoint.model
    cook, plate = get_task("suite_kitchen/cook_l1").language, get_task("suite_kitchen/plate_l2").language
    assert model.instructions == tuple(sorted((cook, plate))) and len(model.metas) == 2
    assert len(model.skills) == found["skills"], "one policy a skill, whichever task's steps it came from"
    frames = frames_of(tmp_path / "cook_l1", cfg)[:5]
    omegas = {}
    for language in (cook, plate):
        actor.reset(language)
        omegas[language] = actor.act(frames[0]).subgoal
    assert not np.array_equal(omegas[cook], omegas[plate]), "each task's own meta-controller"
    with pytest.raises(ConfigError, match=r"a meta-controller for each of 2 tasks.*'make tea' is none of them"):
        actor.reset("make tea")
