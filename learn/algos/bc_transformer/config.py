"""BC-Transformer's settings: the BC family's, and its encoder's size."""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import ConfigError
from ...settings import bounded
from ..bc.config import BCConfig


@dataclass(frozen=True)
class BCTransformerConfig(BCConfig):
    d_model: int = bounded(384, ge=1)
    layers: int = bounded(4, ge=1)
    heads: int = bounded(6, ge=1)
    ffn: int = bounded(1024, ge=1)
    pe_base: float = bounded(10.0, gt=0)  # the temporal encoding's frequency base

    def __post_init__(self) -> None:
        if self.d_model % self.heads:
            raise ConfigError(f"model.d_model {self.d_model} must be a multiple of heads {self.heads}")
