"""LOTUS: BUDS's skills as a library that grows, under one meta-controller conditioned on the task's instruction.

The model has ``max_skills`` (K_max) skill slots from the start, each with its policy and its
meta-controller logit, so the library grows stage after stage without changing a shape: the
mask ``open`` (a buffer, saved with the weights) opens the first K_l logits, K_l being the
library's size, and masking is applied to the logits (the closed ones -inf before the softmax
of the cross-entropy and before the pick), never to probabilities. A model loaded from a
checkpoint keeps the mask it saved; a new stage widens it (``widen``), never narrows it. A
skill the stage opens starts as a copy of its origin's policy (``skill_origins``), copied once
the stage's starting weights are loaded.

The skills' policies see no instruction (a skill is the same in every task); the one
meta-controller sees it (``language``, the pluggable text encoder). It decides from the current
observation alone, in training as at acting every ``meta_every`` steps: the spacing of its
inputs is the same in both (the reference code trained it on consecutive frames and fed it
frames five steps apart). In a lifelong stage only the skills that got new segments learn
(``train_skills``); the others' rows train the meta-controller only, their policies untouched.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import nn

from ...errors import ConfigError
from ...registry import Shapes
from ..buds.model import BUDSPolicy
from .config import LOTUSConfig


class LOTUSPolicy(BUDSPolicy):
    config: LOTUSConfig

    def __init__(self, shapes: Shapes, config: LOTUSConfig) -> None:
        if shapes.skills > config.max_skills:
            raise ConfigError(f"the data's segments hold {shapes.skills} skills and model.max_skills is "
                              f"{config.max_skills}: raise model.max_skills", "model.max_skills")  # fmt: skip
        super().__init__(shapes, config)
        if not shapes.language_dim:
            raise ConfigError("lotus's meta-controller is conditioned on the task's instruction: set "
                              "language.encoder (hashing, or a local model)", "language.encoder")  # fmt: skip
        self.register_buffer("open", torch.zeros(config.max_skills, dtype=torch.bool))
        self.widen(config.open_skills or shapes.skills)
        self._opened_now: list[int] = []  # the skills a load found closed: started from their origins after it
        self.register_load_state_dict_post_hook(self._start_new_skills)

    def slots(self, shapes: Shapes) -> int:
        return self.config.max_skills

    def skill_shapes(self, shapes: Shapes) -> Shapes:
        return dataclasses.replace(shapes, language_dim=0)

    def controllers(self, shapes: Shapes) -> int:
        return 1

    def open_skills(self) -> torch.Tensor:
        return self.open

    def widen(self, skills: int) -> None:
        """Open the first ``skills`` logits (K_l); those already open stay open."""
        if skills > len(self.open):
            raise ConfigError(f"the library has {skills} skills and model.max_skills is {len(self.open)}: raise "
                              "model.max_skills", "model.max_skills")  # fmt: skip
        self.open[:skills] = True

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs) -> None:
        """Weights loaded keep the skills this model opened as well as those they had open: a checkpoint loaded
        for acting has its own mask, a stage started from the last stage's weights its wider one."""
        opened = self.open.clone()
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)
        self._opened_now = torch.nonzero(opened & ~self.open).flatten().tolist()
        self.open |= opened

    def _start_new_skills(self, module: nn.Module, keys: object) -> None:
        """After weights with fewer skills open are loaded: each skill opened since is its origin's policy."""
        for skill in self._opened_now:
            origin = self.config.skill_origins[skill] if skill < len(self.config.skill_origins) else skill
            if origin != skill:
                self.skills[skill].load_state_dict(self.skills[origin].state_dict())
        self._opened_now = []

    def trains(self, skill: int) -> bool:
        return not self.config.train_skills or skill in self.config.train_skills

    def instruction_of(self, language: str) -> int:
        return 0  # one meta-controller for every task: the instruction reaches it as ``language``
