"""LOTUS (continual imitation learning with open-vocabulary skill discovery): a growing library of BUDS's skills
under one meta-controller conditioned on the task's instruction; ``reel lifelong`` grows it stage by stage."""

from __future__ import annotations

from ...registry import register
from ..hbc import HBC
from .config import LOTUSConfig
from .model import LOTUSPolicy


@register
class LOTUS(HBC):
    name = "lotus"
    config = LOTUSConfig
    policy = LOTUSPolicy
