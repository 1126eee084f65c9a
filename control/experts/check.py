"""``reel task expert-check``'s engine: the scripted expert from many seeded resets, per task and suite.

The expert records the demonstrations a policy learns from, so its success rate bounds what can be learnt; a
failure names its cause (the goal predicates left false, or the skill that failed).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable
from dataclasses import dataclass, field

from ..env import PandaEnv
from ..tasks.registry import get_task, suite_members
from .planner import run_expert


@dataclass(frozen=True)
class ExpertRun:
    task: str
    seed: int
    success: bool
    steps: int
    failure: str


@dataclass
class ExpertCheck:
    name: str  # the task or suite asked for
    tasks: list[str]
    seeds: int
    runs: list[ExpertRun] = field(default_factory=list)

    def _of(self, task: str) -> list[ExpertRun]:
        return [r for r in self.runs if r.task == task]

    def success_rate(self, task: str) -> float:
        return sum(r.success for r in self._of(task)) / self.seeds

    def mean_steps(self, task: str) -> float:
        return sum(r.steps for r in self._of(task)) / self.seeds

    @property
    def worst_rate(self) -> float:
        return min(self.success_rate(t) for t in self.tasks)

    def failures(self) -> list[ExpertRun]:
        return sorted((r for r in self.runs if not r.success), key=lambda r: (r.task, r.seed))


def run_batch(job: tuple[str, list[int]]) -> list[ExpertRun]:
    """The expert on one task for some seeds, in one environment (a worker process's unit of work)."""
    name, seeds = job
    env = PandaEnv(get_task(name))
    try:
        return [
            ExpertRun(name, seed, result.success, result.steps, result.failure)
            for seed, result in ((s, run_expert(env, s)) for s in seeds)
        ]
    finally:
        env.close()


def check_expert(name: str, seeds: int, jobs: int = 1, on_runs: Callable[[int], None] | None = None) -> ExpertCheck:
    """The expert on task ``name`` (or every task of suite ``name``) from seeds 0..``seeds``-1, in ``jobs``
    processes; ``on_runs(n)`` as each batch of ``n`` runs ends (progress)."""
    tasks = suite_members(name) or [name]
    get_task(tasks[0])  # fail early on a bad name
    chunk = max(1, seeds // max(1, jobs * 4))
    batches = [(t, list(range(s, min(s + chunk, seeds)))) for t in tasks for s in range(0, seeds, chunk)]
    check = ExpertCheck(name, list(tasks), seeds)

    def collect(runs: list[ExpertRun]) -> None:
        check.runs.extend(runs)
        if on_runs is not None:
            on_runs(len(runs))

    if jobs > 1:
        with multiprocessing.get_context("spawn").Pool(jobs) as pool:
            for runs in pool.imap_unordered(run_batch, batches):
                collect(runs)
    else:
        for batch in batches:
            collect(run_batch(batch))
    return check
