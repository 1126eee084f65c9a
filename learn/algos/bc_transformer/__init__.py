"""BC-Transformer: a transformer over per-modality tokens of a window, acting on the same window of frames as BC."""

from __future__ import annotations

from ...registry import register
from ..bc import BC
from .config import BCTransformerConfig
from .model import BCTransformerPolicy


@register
class BCTransformer(BC):
    name = "bc_transformer"
    config = BCTransformerConfig
    policy = BCTransformerPolicy
