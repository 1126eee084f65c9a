"""LOTUS's settings: BUDS's skills and meta-controller, with room for the skills a lifelong run adds later."""

from __future__ import annotations

from dataclasses import dataclass

from ...settings import bounded
from ..buds.config import BUDSConfig


@dataclass(frozen=True)
class LOTUSConfig(BUDSConfig):
    #: K_max: the skill slots, each with a policy and a meta-controller logit, made at the start so the library grows
    #: without changing the model's shapes; only the first ``open_skills`` are open to the meta-controller
    max_skills: int = bounded(16, ge=1)
    #: K_l: the library's skills this stage (the first K_l logits are open); 0: as many as the data's labels. Set by
    #: ``reel lifelong`` from the library at each stage; a model loaded from a checkpoint keeps the mask it saved
    open_skills: int = bounded(0, ge=0)
    #: the skills whose policies this stage trains (the library's skills that got new segments); (): every one.
    #: The others are left untouched: their rows train only the meta-controller
    train_skills: tuple[int, ...] = ()
    #: per skill, the skill whose policy it starts from (set by ``reel lifelong`` from the library's origins): a
    #: skill these weights open that the loaded ones had closed starts as a copy of its origin's policy; ():
    #: every new skill starts from its own initial weights
    skill_origins: tuple[int, ...] = ()
