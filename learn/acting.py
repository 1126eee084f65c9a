"""A trained policy as the robot loop drives it: one observation frame in, one action (and what led to it) out.

This is the whole of what acting needs from ``learn``: the policy node, evaluation and the
replay debugger call ``load_actor`` and then ``reset`` / ``act``, whatever the algorithm. A
frame is one control step's observation as ``learn.data`` builds it from the robot's
messages: ``obs/<key>`` (unnormalised float rows, as in a dataset) and ``image/<camera>``
(H x W x 3 uint8 at the dataset's image size). The actor keeps its own history window and
normalisation.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from .checkpoint import Checkpoint, load_checkpoint
from .data.spec import DatasetSpec

#: The action space of the recorded demonstrations the policies are trained on (the experts' and teleop's).
ACTION_SPACE = "ee_delta"


@dataclass(frozen=True)
class PolicyStep:
    """One decision: the action (denormalised, the gripper last) and, for hierarchical policies, the skill and
    subgoal that produced it, which the loop publishes in ``PolicyOutput``."""

    action: np.ndarray
    skill_index: int = -1
    subgoal: np.ndarray | None = None


class Actor(Protocol):
    spec: DatasetSpec  # which observations a frame must hold
    action_space: str

    def reset(self, language: str = "") -> None:
        """A new episode of the task described by ``language`` begins: forget the history."""

    def act(self, frame: dict[str, np.ndarray]) -> PolicyStep: ...


class WindowActor:
    """A checkpoint that acts on a window of the latest ``history`` frames (the BC family)."""

    action_space = ACTION_SPACE

    def __init__(self, checkpoint: Checkpoint) -> None:
        self.checkpoint = checkpoint
        self.spec = checkpoint.config.data
        self.history: collections.deque = collections.deque(maxlen=self.spec.history)

    def reset(self, language: str = "") -> None:
        self.history.clear()

    def _normalised(self, frame: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = {}
        for key in self.checkpoint.low_dims:
            value = np.asarray(frame[f"obs/{key}"], dtype=np.float64)
            out[f"obs/{key}"] = self.checkpoint.stats.normalize(f"obs/{key}", value)
        for camera in self.checkpoint.cameras:
            out[f"image/{camera}"] = np.asarray(frame[f"image/{camera}"]).transpose(2, 0, 1)
        return out

    @torch.no_grad()
    def act(self, frame: dict[str, np.ndarray]) -> PolicyStep:
        self.history.append(self._normalised(frame))
        window = [self.history[0]] * (self.spec.history - len(self.history)) + list(self.history)
        batch = {k: torch.from_numpy(np.stack([f[k] for f in window]))[None] for k in window[0]}
        action = self.checkpoint.stats.denormalize("action", self.checkpoint.policy.act(batch)[0].numpy())
        return PolicyStep(np.asarray(action, dtype=float))


def latest_checkpoint(run: str | Path) -> Path:
    """The newest checkpoint of a training run, or ``run`` itself when it is a checkpoint directory."""
    run = Path(run)
    latest = run / "latest"
    if latest.exists():
        return run / "checkpoints" / latest.read_text().strip()
    return run


def load_actor(path: str | Path) -> Actor:
    """The actor of a training run (its latest checkpoint) or of one checkpoint directory."""
    return WindowActor(load_checkpoint(latest_checkpoint(path)))
