"""A trained policy as the robot loop drives it: one observation frame in, one action (and what led to it) out.

This is the whole of what acting needs from ``learn``: the policy node, evaluation and the
replay debugger call ``load_actor`` and then ``reset`` / ``act``, whatever the algorithm. A
frame is one control step's observation as ``learn.data`` builds it from the robot's
messages: ``obs/<key>`` (unnormalised float rows, as in a dataset) and ``image/<camera>``
(H x W x 3 uint8 at the dataset's image size). The actor keeps its own history window and
normalisation. Which actor a checkpoint gets is its algorithm's business
(``learn.registry``): the BC family's is ``learn.algos.bc.actor.WindowActor``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from .checkpoint import load_checkpoint
from .data.spec import DatasetSpec
from .registry import get_algorithm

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


#: Where a run names the checkpoint it acts with, when its selection rollouts chose one (``learn.selection``).
BEST_FILE = "best"


def run_checkpoint(run: str | Path) -> Path:
    """The checkpoint a training run acts with: the best of its selection rollouts (``learn.selection``) when it
    rolled out, else its newest; or ``run`` itself when it is a checkpoint directory."""
    run = Path(run)
    for name in (BEST_FILE, "latest"):
        if (run / name).exists():
            return run / "checkpoints" / (run / name).read_text().strip()
    return run


def load_actor(path: str | Path) -> Actor:
    """The actor of a training run (the checkpoint it acts with, ``run_checkpoint``) or of one checkpoint
    directory, as its algorithm acts."""
    checkpoint = load_checkpoint(run_checkpoint(path))
    return get_algorithm(checkpoint.algo).actor(checkpoint)
