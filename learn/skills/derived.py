"""Features discovery derives from the observations, by the key a discovery config names them with."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np


def objects_near(objects_rel: np.ndarray, near: float) -> np.ndarray:
    """(steps, objects): log(distance from the hand + ``near``) of each object, from ``objects_rel`` rows."""
    distances = np.linalg.norm(objects_rel.reshape(len(objects_rel), -1, 3), axis=-1)
    return np.log(distances + near)


#: key -> (the observation key it reads, how, given the discovery config).
DERIVED: dict[str, tuple[str, Callable[[np.ndarray, Any], np.ndarray]]] = {
    "objects_near": ("objects_rel", lambda rows, config: objects_near(rows, config.near)),
}
