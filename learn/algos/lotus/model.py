"""LOTUS: BUDS's skills as a library that grows, under one meta-controller conditioned on the task's instruction.

The model has ``max_skills`` (K_max) skill slots from the start, each with its policy and its
meta-controller logit, so the library grows stage after stage without changing a shape: the
mask ``open`` (a buffer, saved with the weights) opens the first K_l logits, K_l being the
library's size, and masking is applied to the logits (the closed ones -inf before the softmax
of the cross-entropy and before the pick), never to probabilities. A model loaded from a
checkpoint keeps the mask it saved; a new stage widens it (``widen``), never narrows it. A
skill the stage opens starts as a copy of its origin's policy (``skill_origins``), taken from
the stage's starting weights as they are loaded.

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
        saved = state_dict.get(f"{prefix}open")
        if saved is not None:
            self._start_new_skills(state_dict, prefix, opened & ~saved.bool())
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)
        self.open |= opened

    def _start_new_skills(self, state_dict: dict, prefix: str, new: torch.Tensor) -> None:
        """Each skill these weights open that the loaded ones had closed (``new``, a mask) takes its origin's policy
        from ``state_dict``: torch loads a module's own tensors before its children's, so the skills then load
        their origins' weights."""
        origins = self.config.skill_origins
        for skill in torch.nonzero(new).flatten().tolist():
            origin = origins[skill] if skill < len(origins) else skill
            if origin == skill:
                continue
            source = f"{prefix}skills.{origin}."
            for key in [k for k in state_dict if k.startswith(source)]:
                state_dict[f"{prefix}skills.{skill}.{key.removeprefix(source)}"] = state_dict[key]

    def trains(self, skill: int) -> bool:
        return not self.config.train_skills or skill in self.config.train_skills

    def instruction_of(self, language: str) -> int:
        return 0  # one meta-controller for every task: the instruction reaches it as ``language``
