"""Learners as plugins: an algorithm defined here trains, checkpoints and evaluates through the registry alone;
multi-task data conditions a policy on its instruction (both text encoders); old run folders still load."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.numpy import save_file
from torch import nn

from roboreel.learn.acting import ACTION_SPACE, PolicyStep, load_actor
from roboreel.learn.checkpoint import load_checkpoint
from roboreel.learn.config import TrainConfig
from roboreel.learn.data.dataset import build_datasets
from roboreel.learn.data.language import LanguageConfig, Model2VecText, text_encoder
from roboreel.learn.evaluate import evaluate
from roboreel.learn.registry import ALGORITHMS, Algorithm, Shapes, algorithm_names, register
from roboreel.learn.settings import bounded
from roboreel.learn.train import train
from tests.test_datasets import STEPS, write_known_episode
from tests.test_training_runs import rrd_rows

# --- a toy hierarchical algorithm, known to nothing but this module --------------------------------------------


@dataclass(frozen=True)
class ToyConfig:
    skills: int = bounded(2, ge=1)


class ToyModel(nn.Module):
    """Two networks: a meta-controller choosing a skill, and one linear policy per skill; two loss terms."""

    def __init__(self, shapes: Shapes, config: ToyConfig) -> None:
        super().__init__()
        inputs = sum(shapes.low_dims.values())
        self.meta = nn.Linear(inputs, config.skills)
        self.skills = nn.ModuleList(nn.Linear(inputs, shapes.action_dim) for _ in range(config.skills))

    def inputs(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return torch.cat([v[:, -1].float() for k, v in sorted(batch.items()) if k.startswith("obs/")], dim=-1)

    def forward(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        x, target = self.inputs(batch), batch["action"][:, 0].float()
        skills = nn.functional.mse_loss(self.skills[0](x), target)
        meta = nn.functional.cross_entropy(self.meta(x), torch.zeros(len(x), dtype=torch.long))
        return {"loss": skills + meta, "skills": skills, "meta": meta}


class ToyActor:
    action_space = ACTION_SPACE

    def __init__(self, checkpoint) -> None:
        self.checkpoint, self.spec = checkpoint, checkpoint.config.data
        self.languages: list[str] = []

    def reset(self, language: str = "") -> None:
        self.languages.append(language)

    @torch.no_grad()
    def act(self, frame: dict[str, np.ndarray]) -> PolicyStep:
        stats, model = self.checkpoint.stats, self.checkpoint.model
        batch = {k: torch.from_numpy(stats.normalize(k, np.asarray(frame[k], float)))[None, None]
                 for k in frame if k.startswith("obs/")}  # fmt: skip
        x = model.inputs(batch)
        skill = int(model.meta(x).argmax())
        action = stats.denormalize("action", model.skills[skill](x)[0].numpy())
        return PolicyStep(np.asarray(action, float), skill_index=skill, subgoal=np.zeros(3))


@register
class Toy(Algorithm):
    name = "toy_hierarchy"
    config = ToyConfig

    def build(self, config: TrainConfig, shapes: Shapes) -> ToyModel:
        return ToyModel(shapes, config.model)

    def actor(self, checkpoint) -> ToyActor:
        return ToyActor(checkpoint)


# ------------------------------------------------------------------------------------------------------------------


def _data(episodes) -> dict:
    return {"episodes": episodes, "obs_keys": ["joint_pos", "ee_pos"], "history": 2, "val_fraction": 0}


def test_an_algorithm_defined_in_a_test_trains_checkpoints_and_evaluates_through_the_registry(dataset_dir, tmp_path):
    assert "toy_hierarchy" in algorithm_names() and {"bc", "bc_rnn", "bc_transformer"} <= set(ALGORITHMS)
    run = tmp_path / "run"
    config = TrainConfig.from_dict({"algo": "toy_hierarchy", "model": {"skills": 3}, "data": _data(str(dataset_dir)),
                                    "optim": {"lr": 1e-2, "steps": 40, "batch_size": 8}, "out": str(run),
                                    "log_every": 10})  # fmt: skip
    result = train(config)
    meta = json.loads((result.checkpoint / "meta.json").read_text())
    assert meta["algo"] == "toy_hierarchy" and meta["low_dims"] == {"ee_pos": 3, "joint_pos": 7}
    saved = load_checkpoint(result.checkpoint)
    assert isinstance(saved.model, ToyModel) and len(saved.model.skills) == 3 and saved.config == config
    actor = load_actor(run)
    assert isinstance(actor, ToyActor)
    step = actor.act({"obs/joint_pos": np.zeros(7), "obs/ee_pos": np.zeros(3)})
    assert step.skill_index == 0 and step.subgoal is not None and step.action.shape == (7,)
    # the trainer drew every loss term the algorithm returned, one row per step
    rows = rrd_rows(result.recording)
    assert rows["/loss/train"] == rows["/loss/train_meta"] == rows["/loss/train_skills"] == 40

    evaluation = evaluate(run, "pick_place_cube", seeds=(0,), episodes=1, max_steps=3)
    assert [s.episodes for s in evaluation.per_seed] == [1] and len(evaluation.per_seed[0].paths) == 1
    assert evaluation.per_seed[0].paths[0].exists()


def test_an_algorithms_settings_are_typed_like_every_other(tmp_path):
    config = tmp_path / "toy.yaml"
    config.write_text(f"algo: toy_hierarchy\ndata: {tmp_path}\nmodel:\n  skills: 2\n")
    assert TrainConfig.load(config, ["model.skills=4"]).model == ToyConfig(skills=4)
    with pytest.raises(ValueError, match=r"^--set model\.skills=0: model\.skills takes an int >= 1, got 0$"):
        TrainConfig.load(config, ["model.skills=0"])
    with pytest.raises(ValueError, match=r"unknown setting model\.head; known here: skills"):
        TrainConfig.load(config, ["model.head=gmm"])


# --- multi-task data and language conditioning ---------------------------------------------------------------------

OPEN, CLOSE = "open the drawer", "close the drawer"


def write_model2vec(folder: Path, dim: int = 8) -> dict[str, np.ndarray]:
    """A tiny model2vec folder (a word-level tokenizer.json, embeddings in model.safetensors, config.json)."""
    from tokenizers import Tokenizer, models, normalizers, pre_tokenizers

    words = ["[UNK]", "open", "close", "the", "drawer"]
    tokenizer = Tokenizer(models.WordLevel({w: i for i, w in enumerate(words)}, unk_token="[UNK]"))
    tokenizer.normalizer = normalizers.Lowercase()
    tokenizer.pre_tokenizer = pre_tokenizers.Whitespace()
    folder.mkdir()
    tokenizer.save(str(folder / "tokenizer.json"))
    embeddings = np.random.default_rng(0).normal(size=(len(words), dim)).astype(np.float32)
    save_file({"embeddings": embeddings}, str(folder / "model.safetensors"))
    (folder / "config.json").write_text(json.dumps({"normalize": True}))
    return dict(zip(words, embeddings, strict=True))


def test_a_model2vec_folder_embeds_a_sentence_as_the_mean_of_its_known_tokens(tmp_path):
    rows = write_model2vec(tmp_path / "m2v")
    encoder = Model2VecText(str(tmp_path / "m2v"))
    got = encoder.encode(["Open the DRAWER", "the zebra"])
    expected = np.stack([(rows["open"] + rows["the"] + rows["drawer"]) / 3, rows["the"]])  # zebra: unknown, dropped
    np.testing.assert_allclose(got, expected / np.linalg.norm(expected, axis=1, keepdims=True), rtol=1e-5)
    with pytest.raises(FileNotFoundError, match=r"language\.path .*nowhere.* is not a model2vec folder"):
        Model2VecText(str(tmp_path / "nowhere"))


@pytest.mark.parametrize("encoder", ["hashing", "model2vec"])
def test_a_multi_task_policy_acts_on_the_instruction_it_is_given(tmp_path, encoder):
    """Two tasks in two folders, the same observations, opposite gripper commands: only the instruction tells the
    policy which to do, so its actions follow the instruction given at reset."""
    folders = {OPEN: tmp_path / "open", CLOSE: tmp_path / "close"}
    for text, folder in folders.items():
        folder.mkdir()
        for i in range(2):
            write_known_episode(folder, f"{folder.name}{i}", offset=i, language=text,
                                gripper=(lambda k: 1.0) if text == OPEN else (lambda k: -1.0))  # fmt: skip
    if encoder == "model2vec":
        write_model2vec(tmp_path / "m2v")
    language = {"encoder": encoder, "features": 64, "path": str(tmp_path / "m2v")}
    config = TrainConfig.from_dict({"algo": "bc", "data": _data([str(f) for f in folders.values()]),
                                    "model": {"head": "deterministic", "hidden": [64, 64]}, "language": language,
                                    "optim": {"lr": 3e-3, "steps": 300, "batch_size": 16}, "out": str(tmp_path / "run"),
                                    "cache": str(tmp_path / "cache"), "log_every": 50})  # fmt: skip
    text = text_encoder(config.language)
    train_set, _, _ = build_datasets(config.data, config.cache_dir, text)
    batch = train_set.__getitems__(list(range(len(train_set))))
    assert batch["language"].shape == (2 * 2 * STEPS, text.dim)  # every sample carries its episode's instruction
    first_open = int(np.argmax(train_set.episode_of == 2))  # episodes in path order: close0, close1, open0, open1
    np.testing.assert_array_equal(batch["language"][first_open].numpy(), text.encode([OPEN])[0])
    np.testing.assert_array_equal(batch["language"][0].numpy(), text.encode([CLOSE])[0])

    result = train(config)
    assert json.loads((result.checkpoint / "meta.json").read_text())["language_dim"] == text.dim
    actor = load_actor(result.out)
    frame = {"obs/joint_pos": np.full(7, 5.0), "obs/ee_pos": np.array([1.0, 0, 0])}
    grippers = {}
    for instruction in (OPEN, CLOSE):
        actor.reset(instruction)
        grippers[instruction] = actor.act(frame).action[-1]
    assert grippers[OPEN] > 0.5 and grippers[CLOSE] < -0.5, grippers
    with pytest.raises(ValueError, match="conditioned on the task's language instruction"):
        actor.reset("")


def test_a_language_conditioned_dataset_needs_every_instruction(dataset_dir, tmp_path):
    from roboreel.learn.data.align import DatasetError
    from roboreel.learn.data.spec import DatasetSpec

    with pytest.raises(DatasetError, match="no language_instruction"):
        build_datasets(DatasetSpec(str(dataset_dir)), tmp_path / "cache", text_encoder(LanguageConfig("hashing")))


# --- run folders from before the registry ---------------------------------------------------------------------------


def test_a_run_written_before_algorithms_were_plugins_still_loads(dataset_dir, tmp_path):
    config = TrainConfig.from_dict({"algo": "bc_rnn", "data": _data(str(dataset_dir)), "out": str(tmp_path / "run"),
                                    "model": {"rnn_hidden": 16, "hidden": []},
                                    "optim": {"steps": 10, "batch_size": 8}})  # fmt: skip
    result = train(config)
    frame = {"obs/joint_pos": np.full(7, 3.0), "obs/ee_pos": np.array([2.0, 0, 0])}
    actor = load_actor(result.out)
    actor.reset()
    now = actor.act(frame).action
    # then rewrite it the way the old code wrote it: one flat model section naming the policy, no algorithm in meta
    written = json.loads(config.to_json())
    flat = {"policy": "bc_rnn", **written.pop("model"), "d_model": 384, "layers": 4, "heads": 6, "ffn": 1024,
            "pe_base": 10.0}  # fmt: skip
    del written["algo"], written["language"]
    for path in (result.out / "config.json", result.checkpoint / "config.json"):
        path.write_text(json.dumps({**written, "model": flat}))
    meta = json.loads((result.checkpoint / "meta.json").read_text())
    (result.checkpoint / "meta.json").write_text(json.dumps({k: meta[k] for k in ("step", "low_dims", "cameras")}))
    old = load_actor(result.out)
    old.reset()
    assert old.checkpoint.algo == "bc_rnn" and old.checkpoint.config == config
    np.testing.assert_array_equal(old.act(frame).action, now)


@pytest.mark.parametrize("head", ["deterministic", "gmm"])
def test_bc_rnn_acts_one_lstm_step_at_a_time_exactly_as_on_the_whole_window(dataset_dir, tmp_path, head):
    from roboreel.learn.algos.bc.actor import WindowActor
    from roboreel.learn.algos.bc_rnn.actor import StreamingActor

    data = dataset_dir
    config = TrainConfig.load(
        Path(__file__).resolve().parents[1] / "learn/configs/bc_rnn_lowdim.yaml",
        [f"data={data}", f"out={tmp_path / 'run'}", "optim.steps=30", "optim.batch_size=8", "model.rnn_hidden=32",
         "data.history=4", "data.obs_keys=[joint_pos, ee_pos]", "data.val_fraction=0", f"model.head={head}"],
    )  # fmt: skip
    checkpoint = load_checkpoint(train(config).checkpoint)
    streaming, window = StreamingActor(checkpoint), WindowActor(checkpoint)
    assert isinstance(load_actor(tmp_path / "run"), StreamingActor), "bc_rnn checkpoints act streaming"
    rng = np.random.default_rng(0)
    for _ in range(2):  # the padding at an episode's start, then the sliding window, after each reset
        streaming.reset()
        window.reset()
        for _ in range(9):
            frame = {"obs/joint_pos": rng.normal(size=7), "obs/ee_pos": rng.normal(size=3)}
            np.testing.assert_allclose(streaming.act(frame).action, window.act(frame).action, atol=1e-5)
