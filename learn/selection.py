"""Choosing the checkpoint a run acts with by how often it succeeds, as robomimic does.

The loss does not say which checkpoint is good, and the last is often not the best: one
run of ``bc_rnn_lowdim.yaml`` on 50 demonstrations of ``pick_place_cube`` succeeded in
90%, 100%, 65% and 65% of the same 20 rollouts with its checkpoints at steps 3,000, 4,000,
5,000 and 6,000 (``experiments/results/bc_lowdim.md``). robomimic therefore rolls policies
out while training and reports the best checkpoint. Here a run with ``rollout.every`` set
evaluates each checkpoint at that interval (from ``rollout.start`` on) with the very code of
``reel eval`` (``learn.evaluate``), logs the success rate into its curves, and writes the
best checkpoint's name into ``RUN/best`` with its record in ``RUN/selection.json``. A run
folder then acts with that checkpoint (``learn.acting.run_checkpoint``); ``latest`` stays
where ``--resume`` goes on from.

The selection rollouts start from their own reset seeds (``rollout.seed``, 1000 by default,
and ``reel eval`` uses 0, 1, 2), so the success rate ``reel eval`` reports for the chosen
checkpoint is measured on scenes the choice never saw. Ties go to the earlier checkpoint.
"""

from __future__ import annotations

import json
import random
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from .acting import BEST_FILE
from .config import RolloutConfig
from .errors import ConfigError

#: How each evaluated checkpoint did (the one chosen is named in ``acting.BEST_FILE``).
RECORD_FILE = "selection.json"


@dataclass(frozen=True)
class Selected:
    checkpoint: str  # its name under RUN/checkpoints
    success_rate: float
    rollouts: int


def best_of(evaluated: dict[str, float]) -> str:
    """The checkpoint with the highest success rate, the earliest evaluated of those that tie."""
    return max(evaluated, key=evaluated.__getitem__)  # max keeps the first of equal keys


class Selection:
    """The evaluations of one run's checkpoints, kept in ``RUN/selection.json`` (a resumed run reads them back)."""

    def __init__(self, run: Path, config: RolloutConfig, tasks: list[str]) -> None:
        if not tasks:
            raise ConfigError("rollout.every is set but the training episodes name no task: set rollout.task")
        self.run, self.config, self.tasks = run, config, tasks
        path = run / RECORD_FILE
        self.evaluated: dict[str, float] = json.loads(path.read_text())["success_rate"] if path.exists() else {}

    def evaluate(self, checkpoint: Path) -> float:
        """The checkpoint's success rate over ``episodes`` rollouts of each task; it becomes ``best`` if higher."""
        from .evaluate import evaluate  # a robot node and the simulator: imported only by runs that roll out

        # Rollouts seed the random generators themselves: training goes on with its own streams, as if none ran.
        saved = random.getstate(), np.random.get_state()
        with torch.random.fork_rng(devices=[]):
            rates = [
                evaluate(checkpoint, task, seeds=(self.config.seed,), episodes=self.config.episodes,
                         max_steps=self.config.max_steps).success_rate
                for task in self.tasks
            ]  # fmt: skip
        random.setstate(saved[0])
        np.random.set_state(saved[1])
        rate = sum(rates) / len(rates)
        self.evaluated[checkpoint.name] = rate
        best = best_of(self.evaluated)
        (self.run / BEST_FILE).write_text(best + "\n")
        record = {"tasks": self.tasks, "episodes": self.config.episodes, "seed": self.config.seed,
                  "success_rate": self.evaluated, "best": best}  # fmt: skip
        (self.run / RECORD_FILE).write_text(json.dumps(record, indent=2) + "\n")
        return rate

    def best(self) -> Selected | None:
        if not self.evaluated:
            return None
        name = best_of(self.evaluated)
        return Selected(name, self.evaluated[name], self.config.episodes * len(self.tasks))
