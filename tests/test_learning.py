"""Models and training: the GMM head against a closed form, a tiny policy overfitting a tiny dataset,
checkpoints that give back the same outputs, resuming, configs."""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from roboreel.cli.main import main as reel
from roboreel.learn.algos.bc_transformer.config import BCTransformerConfig
from roboreel.learn.algos.bc_transformer.model import BCTransformerPolicy, temporal_encoding
from roboreel.learn.checkpoint import load_checkpoint
from roboreel.learn.config import TrainConfig
from roboreel.learn.data.dataset import build_datasets
from roboreel.learn.models.heads import GMMHead
from roboreel.learn.registry import Shapes
from roboreel.learn.train import train
from roboreel.replay.index import episodes_in
from tests.test_datasets import STEPS, write_known_episode

ROOT = Path(__file__).resolve().parents[1]


def test_the_gmm_log_likelihood_is_the_mixtures_closed_form():
    head = GMMHead(features=1, action_dim=2, modes=2, min_std=1e-4)
    means, raw_scales, logits = np.array([[0.3, -0.2], [-0.5, 0.6]]), np.array([[0.1, -0.4], [0.7, 0.2]]), [0.4, -0.9]
    with torch.no_grad():
        for layer in (head.means, head.scales, head.logits):
            layer.weight.zero_()
        head.means.bias.copy_(torch.tensor(np.arctanh(means).ravel()))  # tanh gives the means back
        head.scales.bias.copy_(torch.tensor(raw_scales.ravel()))
        head.logits.bias.copy_(torch.tensor(logits))
        x = torch.tensor([[0.1, 0.2]])
        ours = float(head.distribution(torch.zeros(1, 1)).log_prob(x))
    stds = np.log1p(np.exp(raw_scales)) + 1e-4  # softplus + the floor
    weights = np.exp(logits) / np.exp(logits).sum()
    density = sum(
        w * np.prod(np.exp(-0.5 * ((x.numpy()[0] - m) / s) ** 2) / (s * math.sqrt(2 * math.pi)))
        for w, m, s in zip(weights, means, stds, strict=True)
    )
    assert ours == pytest.approx(math.log(density), rel=1e-6)


def test_a_gmm_acts_with_its_most_likely_mode_or_samples_one():
    means = np.array([[0.3, -0.2], [-0.5, 0.6]])
    heads = {acting: GMMHead(features=1, action_dim=2, modes=2, acting=acting) for acting in ("mode", "sample")}
    for head in heads.values():
        with torch.no_grad():
            for layer in (head.means, head.logits):
                layer.weight.zero_()
            head.means.bias.copy_(torch.tensor(np.arctanh(means).ravel()))
            head.logits.bias.copy_(torch.tensor([0.1, 0.0]))  # mode 0 barely the more likely
    x = torch.zeros(200, 1)
    with torch.no_grad():
        acted, sampled = heads["mode"].act(x).numpy(), heads["sample"].act(x).numpy()
    np.testing.assert_allclose(acted, np.repeat(means[:1], 200, axis=0), atol=1e-6)
    picked = np.isclose(sampled[:, 0], means[1, 0], atol=1e-3)
    assert 0.3 < picked.mean() < 0.7, "sampling draws either mode by its weight"
    with pytest.raises(ValueError, match="unknown GMM acting"):
        GMMHead(1, 2, acting="argmax")


def test_the_temporal_encoding_uses_the_given_base():
    pe = temporal_encoding(3, 4, base=10.0)
    np.testing.assert_allclose(
        pe[2].numpy(), [math.sin(2), math.cos(2), math.sin(2 / 10**0.5), math.cos(2 / 10**0.5)], rtol=1e-6
    )


@pytest.fixture
def dataset_dir(tmp_path) -> Path:
    directory = tmp_path / "episodes"
    directory.mkdir()
    for i in range(2):
        write_known_episode(directory, f"ep{i}", offset=i, gripper=lambda k: 1.0 if k > STEPS // 2 else -1.0)
    return directory


def _config(dataset_dir: Path, out: Path, algo: str = "bc", **model) -> TrainConfig:
    return TrainConfig.from_dict(
        {
            "data": {
                "episodes": str(dataset_dir),
                "obs_keys": ["joint_pos", "ee_pos"],
                "history": 2,
                "val_fraction": 0,
            },
            "algo": algo,
            "model": {"head": "deterministic", "hidden": [64, 64], **model},
            "optim": {"lr": 3e-3, "steps": 600, "batch_size": 8},
            "out": str(out),
            "checkpoint_every": 100,
            "log_every": 20,
        }
    )


def test_a_tiny_policy_overfits_a_tiny_dataset_and_its_checkpoint_gives_the_same_actions(dataset_dir, tmp_path):
    config = _config(dataset_dir, tmp_path / "run")
    result = train(config)
    assert result.steps == 600 and result.train_loss < 2e-3  # normalised actions: MSE near zero
    with open(result.out / "loss.csv") as f:
        losses = [float(r["train_loss"]) for r in csv.DictReader(f)]
    assert losses[0] > 10 * losses[-1] and (result.out / "loss.png").stat().st_size > 0
    saved = load_checkpoint(result.checkpoint)
    train_set, _, stats = build_datasets(config.data, config.cache_dir)
    batch = torch.utils.data.default_collate([train_set[i] for i in range(len(train_set))])
    predicted = stats.denormalize("action", saved.model.act(batch).numpy())
    target = stats.denormalize("action", batch["action"][:, 0].numpy())
    np.testing.assert_allclose(predicted[:, 0], target[:, 0], atol=0.3)  # the step number, from joint positions
    fresh = load_checkpoint(result.checkpoint)
    assert torch.equal(fresh.model.act(batch), saved.model.act(batch))
    assert saved.step == 600 and saved.config == config and saved.stats.keys() == stats.keys()
    assert saved.algo == "bc" and json.loads((result.checkpoint / "meta.json").read_text())["algo"] == "bc"


def test_a_checkpoint_whose_weights_the_model_no_longer_has_is_refused_naming_it_and_the_fix(dataset_dir, tmp_path):
    from safetensors.torch import load_file, save_file

    from roboreel.learn.errors import CheckpointError

    short = {"lr": 3e-3, "steps": 20, "batch_size": 8}
    result = train(TrainConfig.from_dict({**_as_dict(_config(dataset_dir, tmp_path / "run")), "optim": short}))
    weights = result.checkpoint / "model.safetensors"
    saved = load_file(weights)  # as an older version's model would have named one of its layers
    first = next(iter(saved))
    save_file({("old_" + k if k == first else k): v for k, v in saved.items()}, weights)
    with pytest.raises(CheckpointError, match=r"do not fit the bc model.*train it again") as refused:
        load_checkpoint(result.checkpoint)
    assert str(result.checkpoint) in str(refused.value) and first in str(refused.value)


def test_observation_noise_perturbs_the_low_dim_inputs_the_trainer_sees(dataset_dir, tmp_path):
    from roboreel.learn.data.augment import observation_noise

    rows = torch.zeros(2000, 10, 3)
    assert observation_noise(rows, 0.0) is rows
    noisy = observation_noise(rows, 0.1, torch.Generator().manual_seed(0))
    assert float(noisy.std()) == pytest.approx(0.1, rel=0.02) and abs(float(noisy.mean())) < 0.005
    short = {"lr": 3e-3, "steps": 300, "batch_size": 8}
    clean = train(TrainConfig.from_dict({**_as_dict(_config(dataset_dir, tmp_path / "clean")), "optim": short}))
    noised = train(TrainConfig.from_dict({**_as_dict(_config(dataset_dir, tmp_path / "noised")), "optim": short,
                                          "augment": {"obs_noise": 2.0}}))  # fmt: skip
    # the step number is read off the joint positions; buried in noise it cannot be fitted
    assert noised.train_loss > 10 * clean.train_loss


@pytest.mark.parametrize("policy", ["bc_rnn", "bc_transformer"])
def test_recurrent_and_transformer_policies_learn_with_a_gmm_head(dataset_dir, tmp_path, policy):
    sizes = {"rnn_hidden": 32} if policy == "bc_rnn" else {"d_model": 24, "heads": 6, "layers": 1, "ffn": 32}
    config = _config(dataset_dir, tmp_path / policy, algo=policy, head="gmm", hidden=[32], **sizes)
    result = train(config)
    with open(result.out / "loss.csv") as f:
        losses = [float(r["train_loss"]) for r in csv.DictReader(f)]
    assert losses[-1] < losses[0] - 2.0  # the negative log-likelihood falls well below where it started


def test_a_run_resumes_from_its_latest_checkpoint(dataset_dir, tmp_path):
    out = tmp_path / "run"
    first = train(
        TrainConfig.from_dict(
            {**_as_dict(_config(dataset_dir, out)), "optim": {"lr": 3e-3, "steps": 100, "batch_size": 8}}
        )
    )
    assert (out / "latest").read_text().strip() == "step-100" and first.steps == 100
    resumed = train(_config(dataset_dir, out), resume=True)
    assert resumed.steps == 600
    with open(out / "loss.csv") as f:
        steps = [int(r["step"]) for r in csv.DictReader(f)]
    assert steps == sorted(steps) and steps[-1] == 600 and 120 in steps


def _as_dict(config: TrainConfig) -> dict:
    return json.loads(config.to_json())


def test_configs_load_with_typed_overrides_and_reject_unknown_keys(tmp_path):
    config = TrainConfig.load(ROOT / "learn/configs/bc_rnn_lowdim.yaml", ["data=somewhere", "out=RUN", "optim.steps=7"])
    assert config.data.episodes == "somewhere" and config.out == "RUN" and config.optim.steps == 7
    assert config.algo == "bc_rnn" and config.data.history == 10 and config.model.modes == 5
    assert (config.model.rnn_hidden, config.model.rnn_layers) == (256, 1) and config.model.hidden == ()
    assert config.optim.lr == 1e-3 and config.rollout.every == 1000, "checkpoints chosen by selection rollouts"
    large = TrainConfig.load(ROOT / "learn/configs/bc_rnn_lowdim_robomimic.yaml")
    assert (large.model.rnn_hidden, large.model.rnn_layers, large.optim.steps) == (400, 2, 10000)
    assert large.data == TrainConfig.load(ROOT / "learn/configs/bc_rnn_lowdim.yaml").data, "the same observations"
    image = TrainConfig.load(ROOT / "learn/configs/bc_transformer_image.yaml")
    assert image.algo == "bc_transformer" and image.data.cameras == ("agentview", "eye_in_hand")
    assert image.model.heads == 6 and image.model.layers == 4 and image.model.hidden == (1024, 1024)
    with pytest.raises(ValueError, match=r"unknown setting optim\.stepz"):
        TrainConfig.load(ROOT / "learn/configs/bc_rnn_lowdim.yaml", ["optim.stepz=7"])
    with pytest.raises(ValueError, match=r"--set algo=gpt: unknown algorithm 'gpt'; known: bc, bc_rnn, bc_transformer"):
        TrainConfig.load(ROOT / "learn/configs/bc_rnn_lowdim.yaml", ["algo=gpt"])
    with pytest.raises(ValueError, match=r"unknown setting model\.d_model"):  # bc_rnn's settings have no d_model
        TrainConfig.load(ROOT / "learn/configs/bc_rnn_lowdim.yaml", ["model.d_model=8"])


def test_reel_train_runs_a_config_as_written(dataset_dir, tmp_path, capsys):
    args = ["--set", f"data={dataset_dir}", "--set", f"out={tmp_path / 'run'}", "--set", "optim.steps=20",
            "--set", "model.rnn_hidden=16", "--set", "data.val_fraction=0.5", "--set", "log_every=5"]  # fmt: skip
    assert reel(["train", "--config", str(ROOT / "learn/configs/bc_rnn_lowdim.yaml"), *args]) == 0
    printed = capsys.readouterr().out
    assert (
        "validation loss" in printed and (tmp_path / "run" / "checkpoints" / "step-20" / "model.safetensors").exists()
    )


def test_a_policy_takes_extra_tokens(dataset_dir):
    config = BCTransformerConfig(d_model=12, heads=2, layers=1, ffn=16, hidden=())
    policy = BCTransformerPolicy(Shapes({"joint_pos": 7}, (), 7), config)
    batch = {"obs/joint_pos": torch.zeros(2, 3, 7)}
    assert policy.tokens(batch).shape == (2, 3, 12)
    assert policy.tokens(batch, extra=torch.zeros(2, 4, 12)).shape == (2, 7, 12)  # e.g. one token per object
    assert STEPS > 0


def test_reel_eval_records_every_rollout_and_reports_success_per_seed(dataset_dir, tmp_path, capsys):
    from roboreel.replay.check import check_episode
    from roboreel.replay.episode_reader import EpisodeReader

    run = tmp_path / "run"
    train(TrainConfig.from_dict({**_as_dict(_config(dataset_dir, run)), "optim": {"steps": 20, "batch_size": 8}}))
    args = ["eval", str(run), "--task", "pick_place_cube", "--episodes", "2", "--seeds", "0,1", "--max-steps", "5"]
    assert reel([*args, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["task"] == "pick_place_cube" and [s["seed"] for s in result["per_seed"]] == [0, 1]
    assert result["success_rate"] == 0.0 and all(s["episodes"] == 2 for s in result["per_seed"])
    rollouts = sorted((run / "eval" / "pick_place_cube").glob("seed-*/*.mcap"))
    assert len(rollouts) == 4
    for path in rollouts:
        assert check_episode(path) == []
        with EpisodeReader(path) as r:
            assert r.metadata.source == "policy" and r.metadata.outcome == "failure"
            actions = [m.message for m in r.messages("panda/action")]
            outputs = {m.message.obs_stamp.ToNanoseconds(): m.message for m in r.messages("panda/policy_output")}
        assert len(actions) == 5, "the robot stops at the step budget"
        for action in actions:  # every applied action is what the policy produced for that observation
            assert list(outputs[action.obs_stamp.ToNanoseconds()].action.values) == list(action.values)
    assert (run / "eval" / "pick_place_cube.md").read_text().count("seed") == 2


def test_torchrun_trains_two_data_parallel_replicas_that_end_identical(dataset_dir, tmp_path):
    import subprocess
    import sys

    run = tmp_path / "ddp"
    command = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port", "29517",
               "-m", "roboreel.cli.main", "train", "--config", str(ROOT / "learn/configs/bc_rnn_lowdim.yaml"),
               "--set", f"data={dataset_dir}", "--set", "data.obs_keys=[joint_pos, ee_pos]", "--set", f"out={run}",
               "--set", "optim.steps=10", "--set", "optim.batch_size=4", "--set", "model.rnn_hidden=16",
               "--set", "data.history=2", "--set", "log_every=5"]  # fmt: skip
    done = subprocess.run(
        command, capture_output=True, text=True, timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"}
    )
    assert done.returncode == 0, done.stderr[-3000:]
    replicas = json.loads((run / "replicas.json").read_text())
    assert replicas["world_size"] == 2 and len(set(replicas["digests"])) == 1
    saved = load_checkpoint(run / "checkpoints" / "step-10")
    from roboreel.learn.train import weights_digest

    assert weights_digest(saved.model) == replicas["digests"][0]


def test_a_trained_run_is_a_policy_for_the_debugger(dataset_dir, tmp_path, capsys):
    run = tmp_path / "run"
    train(TrainConfig.from_dict({**_as_dict(_config(dataset_dir, run)), "optim": {"steps": 10, "batch_size": 8}}))
    demos = tmp_path / "demos"
    record = ["record", "--task", "pick_place_cube", "--device", "scripted", "--episodes", "1", "--out", str(demos)]
    assert reel([*record, "--speed", "8", "--max-steps", "60"]) == 0
    episode = next(iter(episodes_in(demos)))
    capsys.readouterr()
    assert reel(["debug", str(episode), "--policy", str(run)]) == 0
    assert "mean_error" in capsys.readouterr().out
    assert (
        reel(["debug", str(episode), "--policy", str(run), "--branch", "5", "--max-steps", "3", "--out", str(tmp_path)])
        == 0
    )
    assert len(list(tmp_path.glob("*branch5*.mcap"))) == 1
