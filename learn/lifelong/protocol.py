"""LIBERO's lifelong protocol: which tasks each stage learns, from which demonstrations, evaluated how often.

The base stage learns the suite's first ``base_tasks`` tasks together from ``base_demos``
demonstrations each; every later stage learns the next task from ``lifelong_demos``. A
stage's training is evaluated at ``points`` evenly spaced checkpoints, the first before
its first step (LIBERO: every 5 of 50 epochs, 11 points), each on that stage's new tasks
with ``rollouts`` rollouts; the stage keeps its best checkpoint and evaluates it on every
earlier task. The seed's budget is the default; ``reel lifelong`` can scale it down (the
same for every algorithm), and the results say by how much.

The algorithms differ in what a stage trains on and what it trains:

- ``sequential``: the new tasks' demonstrations only, fine-tuning the last stage's policy;
- ``er``: those and a replay buffer of every earlier task's (``buffer_steps`` steps of
  demonstrations a task, whole demonstrations; 1,000 samples a task is LIBERO's ``n_memories`` as we know it);
- ``lotus``: the same data as ER, the skills from the growing library (``library``), only the
  skills with new segments and the meta-controller trained;
- ``lotus_frozen``: LOTUS with the library frozen after the base stage (no new skill: every
  later segment joins its nearest skill), the ablation.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Literal

from ..errors import ConfigError

ALGORITHMS = ("lotus", "er", "sequential", "lotus_frozen")
Algo = Literal["lotus", "er", "sequential", "lotus_frozen"]
#: the algorithms that differ only after the base stage: sequential's replay and the frozen library start in stage 2
TWINS: dict[str, Algo] = {"er": "sequential", "sequential": "er", "lotus": "lotus_frozen", "lotus_frozen": "lotus"}
#: the settings only the stages after the base stage read: runs that differ in these alone share a base stage
LIFELONG_ONLY = ("lifelong_demos", "lifelong_steps", "buffer_steps", "stages")


@dataclass(frozen=True)
class Protocol:
    suite: str
    algo: Algo
    seed: int = 0
    base_tasks: int = 6
    base_demos: int = 50
    lifelong_demos: int = 10
    stages: int = 0  # how many stages to run; 0: every task of the suite
    points: int = 11  # checkpoints evaluated a stage, the first before training
    rollouts: int = 20  # per evaluation of a task
    max_steps: int = 600  # control steps before a rollout fails (LIBERO's 600)
    #: > 0: a task's rollouts fail after this many times its demonstrations' mean length instead (the expert takes
    #: 150 to 850 steps on LIBERO-Goal's tasks: one budget for all is too short for some, most of it waste for others)
    max_steps_factor: float = 0.0
    base_steps: int = 5000  # training steps of the base stage
    lifelong_steps: int = 2000  # training steps of each later stage
    buffer_steps: int = 1000  # ER's replay buffer: demonstrations of at least this many steps per earlier task
    join_threshold: float = 0.2  # LOTUS: a new segment whose silhouette in its nearest skill is above joins it
    #: DART noise (position m, rotation rad, correlation) on the scripted expert's demonstrations: without it a
    #: low-dimensional BC-RNN never sees a recovery (experiments/results/bc_lowdim.md); (0, 0, 0): none
    perturb: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "perturb", tuple(float(v) for v in self.perturb))  # read back from JSON: a list
        if len(self.perturb) != 3:
            raise ConfigError(f"perturb is {self.perturb}: three values, position, rotation and correlation")
        if self.algo not in ALGORITHMS:
            raise ConfigError(f"unknown lifelong algorithm {self.algo!r}; known: {', '.join(ALGORITHMS)}")
        if self.points < 2:
            raise ConfigError(f"points is {self.points}: a stage is evaluated before and after training at least")

    @property
    def replays(self) -> bool:
        return self.algo != "sequential"

    @property
    def twin(self) -> Algo:
        """The algorithm whose base stage is this one's, trained on the same data with the same settings."""
        return TWINS[self.algo]

    def same_base(self, other: Protocol) -> bool:
        """Whether ``other``'s base stage is this one's (the same suite, seed, base budget and evaluation, by this
        algorithm or its twin): a twin's, or that of a run of a sweep over what only the later stages read (ER
        with 10, 15, 20 demonstrations a lifelong task) trains and evaluates the same base stage."""
        if other.algo not in (self.algo, self.twin):
            return False
        return replace(other, algo=self.algo, **{name: getattr(self, name) for name in LIFELONG_ONLY}) == self

    @property
    def hierarchical(self) -> bool:
        return self.algo.startswith("lotus")

    def plan(self, tasks: list[str]) -> list[list[str]]:
        """The tasks of each stage, from the suite's tasks in order."""
        if len(tasks) <= self.base_tasks:
            raise ConfigError(f"{self.suite} has {len(tasks)} tasks: the base stage takes {self.base_tasks} and "
                              "a lifelong stage needs one more")  # fmt: skip
        stages = [tasks[: self.base_tasks], *([t] for t in tasks[self.base_tasks :])]
        return stages[: self.stages] if self.stages else stages

    def demos(self, stage: int) -> int:
        """Demonstrations a task of ``stage`` (from 1) learns from."""
        return self.base_demos if stage == 1 else self.lifelong_demos

    def demos_folder(self) -> str:
        """The name of the folder of the demonstrations (shared by the runs of every algorithm and seed)."""
        return "demos" + ("-perturbed-" + "-".join(f"{v:g}" for v in self.perturb) if any(self.perturb) else "")

    def record_flags(self) -> list[str]:
        """``reel record``'s flags for the demonstrations' perturbation."""
        if not any(self.perturb):
            return []
        names = ("--perturb-position", "--perturb-rotation", "--perturb-correlation")
        return [a for name, value in zip(names, self.perturb, strict=True) for a in (name, f"{value:g}")]

    def steps(self, stage: int) -> int:
        return self.base_steps if stage == 1 else self.lifelong_steps

    def checkpoints(self, stage: int) -> list[int]:
        """The training steps evaluated in ``stage``: evenly spaced from 0 to its last."""
        last = self.steps(stage)
        return [round(i * last / (self.points - 1)) for i in range(self.points)]

    def to_dict(self) -> dict:
        return asdict(self)

    def key(self) -> str:
        """A folder name for the run of this protocol: the algorithm and the seed (the rest is in protocol.json)."""
        return str(Path(self.algo) / f"seed-{self.seed}")
