"""What every policy of the behavioural-cloning family is configured with: its action head and image encoder."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from ...settings import bounded


@dataclass(frozen=True)
class BCConfig:
    head: Literal["gmm", "deterministic"] = "gmm"
    modes: int = bounded(5, ge=1)
    min_std: float = bounded(1e-4, gt=0)
    gmm_acting: Literal["mode", "sample"] = "mode"  # heads.GMMHead
    hidden: tuple[int, ...] = bounded((1024, 1024), ge=1)  # BC's MLP, and the MLP before the head of the others
    image_features: int = bounded(64, ge=1)
    resnet_stages: int = bounded(3, ge=1, le=4)
