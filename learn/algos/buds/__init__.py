"""BUDS (Bottom-Up Discovery of Sensorimotor Skills): per-skill goal-conditioned policies under a meta-controller,
trained on the segments a discovery run found (``reel discover``)."""

from __future__ import annotations

from ...registry import register
from ..hbc import HBC
from .config import BUDSConfig
from .model import BUDSPolicy


@register
class BUDS(HBC):
    name = "buds"
    config = BUDSConfig
    policy = BUDSPolicy
