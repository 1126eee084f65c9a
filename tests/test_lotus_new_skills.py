"""A skill LOTUS opens in a later stage starts as a copy of its origin's policy, the others as they were."""

from __future__ import annotations

from pathlib import Path

import torch

from roboreel.learn.config import TrainConfig
from roboreel.learn.registry import Shapes, get_algorithm

CONFIG = Path(__file__).resolve().parents[1] / "learn" / "configs" / "lifelong_lotus.yaml"
SHAPES = Shapes(low_dims={"ee_pos": 3, "gripper": 2}, cameras=(), action_dim=7, language_dim=8, skills=2)
SMALL = ["model.max_skills=5", "model.rnn_hidden=8", "model.meta_hidden=[8]", "model.goal_hidden=[8]"]


def _model(*overrides: str, seed: int = 0) -> torch.nn.Module:
    torch.manual_seed(seed)
    return get_algorithm("lotus").build(TrainConfig.load(CONFIG, [*SMALL, *overrides]), SHAPES)


def _same(a: torch.nn.Module, b: torch.nn.Module) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a.state_dict().values(), b.state_dict().values(), strict=True))


def test_a_skill_opened_by_a_stage_starts_as_its_origins_policy_and_the_old_ones_load_as_saved():
    stage_1 = _model("model.open_skills=2", seed=1)
    stage_2 = _model("model.open_skills=4", "model.skill_origins=[0,1,1,0]", seed=2)
    assert not _same(stage_2.skills[2], stage_1.skills[1]), "built apart, the weights differ"
    stage_2.load_state_dict(stage_1.state_dict())
    assert stage_2.open.tolist() == [True] * 4 + [False]
    assert _same(stage_2.skills[0], stage_1.skills[0]) and _same(stage_2.skills[1], stage_1.skills[1])
    assert _same(stage_2.skills[2], stage_1.skills[1]) and _same(stage_2.skills[3], stage_1.skills[0])

    # loading weights that already had the skill open (a checkpoint of the stage itself) copies nothing
    trained = _model("model.open_skills=4", "model.skill_origins=[0,1,1,0]", seed=3)
    again = _model("model.open_skills=4", "model.skill_origins=[0,1,1,0]", seed=4)
    again.load_state_dict(trained.state_dict())
    assert _same(again, trained)


def test_without_origins_a_new_skill_starts_from_its_slots_untrained_weights():
    stage_1 = _model("model.open_skills=2", seed=1)
    stage_2 = _model("model.open_skills=3", seed=2)
    stage_2.load_state_dict(stage_1.state_dict())
    assert _same(stage_2.skills[2], stage_1.skills[2]) and not _same(stage_2.skills[2], stage_1.skills[1])
