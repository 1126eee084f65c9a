"""Closed-loop evaluation: a trained policy driving the simulated robot through the same loop and controller.

Each rollout runs on the nodes everything else runs on (``control.rollouts``): the robot
node, in this process or a ``reel robot`` reached through the router, in lock-step with a
policy node, and a recorder writing the rollout as an episode (source ``policy``, with the
policy's outputs) under ``<run>/eval/<task>/seed-<S>/``, so a failure can be viewed and
re-simulated like any demonstration. An evaluation seed fixes both the resets (``seed *
10000 + i`` for rollout ``i``) and the policy's sampling; the result is the success rate
per seed and their mean and standard deviation, written next to the run as CSV and
Markdown. For a hierarchical policy each rollout also keeps the skills it ran, in order
(``SeedResult.skills``), and ``skill_table`` says how many rollouts reached each skill and
how many failed in it: where a long task breaks down. Why the others failed is counted too
(``failure_table``: a rollout out of steps says which of the goal's predicates were unmet).
A suite evaluates each of its tasks and writes the per-task table as well. A requested stop
(``stop``: SIGTERM and the like, ``cli.stopping``) ends the evaluation after the rollout
under way: the result holds the rollouts done, and says it was stopped.
"""

from __future__ import annotations

import json
import threading
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from roboreel.control.rollouts import RobotSetup, Rollouts
from roboreel.control.tasks.registry import suite_tasks
from roboreel.control.tasks.spec import TaskSpecError
from roboreel.schemas.episode_meta import new_episode_id
from roboreel.schemas.transport import DEFAULT_ROUTER

from .acting import load_actor, run_checkpoint
from .robot_policy import ActorPolicy

#: Reset seeds per evaluation seed: rollout ``i`` of seed ``s`` resets with ``s * RESETS_PER_SEED + i``.
RESETS_PER_SEED = 10_000


@dataclass(frozen=True)
class SeedResult:
    seed: int
    successes: int
    episodes: int
    paths: tuple[Path, ...]
    #: per rollout, the skills a hierarchical policy ran in order (each stretch once), and whether it succeeded
    skills: tuple[tuple[int, ...], ...] = ()
    succeeded: tuple[bool, ...] = ()
    reasons: tuple[str, ...] = ()  # per rollout, why it ended as it did ("ran out of steps (1500) with ... unmet")

    @property
    def success_rate(self) -> float:
        return self.successes / self.episodes if self.episodes else 0.0


@dataclass(frozen=True)
class Evaluation:
    run: Path
    task: str
    variant: str | None
    per_seed: tuple[SeedResult, ...]
    stopped: bool = False  # a stop was requested: ``per_seed`` holds the rollouts done before it

    @property
    def success_rate(self) -> float:
        return float(np.mean([s.success_rate for s in self.per_seed]))

    @property
    def std(self) -> float:
        return float(np.std([s.success_rate for s in self.per_seed]))

    def skill_table(self) -> list[tuple[int, int, int]]:
        """Per skill a hierarchical policy ran: (skill, rollouts that ran it, failed rollouts that ended in it),
        in order of skill; [] for a flat policy."""
        runs = [(run, ok) for s in self.per_seed for run, ok in zip(s.skills, s.succeeded, strict=True) if run]
        every = sorted({k for run, _ in runs for k in run})
        return [(k, sum(k in run for run, _ in runs), sum(run[-1] == k and not ok for run, ok in runs)) for k in every]

    def failure_table(self) -> list[tuple[str, int]]:
        """Why the failed rollouts failed: each reason and how many ended with it, the most common first."""
        failed = Counter(r for s in self.per_seed for r, ok in zip(s.reasons, s.succeeded, strict=True) if not ok)
        return failed.most_common()

    def to_json(self) -> str:
        return json.dumps(
            {
                "task": self.task,
                "variant": self.variant,
                "run": str(self.run),
                "success_rate": self.success_rate,
                "std": self.std,
                "stopped": self.stopped,
                "per_seed": [
                    {
                        "seed": s.seed,
                        "success_rate": s.success_rate,
                        "successes": s.successes,
                        "episodes": s.episodes,
                        "reasons": list(s.reasons),
                        **({"skills": [list(run) for run in s.skills]} if any(s.skills) else {}),
                    }
                    for s in self.per_seed
                ],
            },
            indent=2,
        )

    def write_tables(self) -> tuple[Path, Path]:
        stem = self.run / "eval" / (self.task + (f"-{self.variant}" if self.variant else ""))
        stem.parent.mkdir(parents=True, exist_ok=True)
        csv_lines = ["seed,success_rate,successes,episodes"] + [
            f"{s.seed},{s.success_rate:.4f},{s.successes},{s.episodes}" for s in self.per_seed
        ]
        stem.with_suffix(".csv").write_text("\n".join(csv_lines) + "\n")
        md = [f"| {self.task} | success rate |", "| --- | --- |"]
        md += [f"| seed {s.seed} | {s.success_rate:.0%} ({s.successes}/{s.episodes}) |" for s in self.per_seed]
        md.append(f"| mean ± std | {self.success_rate:.1%} ± {self.std:.1%} |")
        stem.with_suffix(".md").write_text("\n".join(md) + "\n")
        return stem.with_suffix(".csv"), stem.with_suffix(".md")


@dataclass(frozen=True)
class SuiteEvaluation:
    run: Path
    suite: str
    tasks: tuple[Evaluation, ...]

    @property
    def success_rate(self) -> float:
        return float(np.mean([t.success_rate for t in self.tasks]))

    def to_json(self) -> str:
        return json.dumps({"suite": self.suite, "run": str(self.run), "success_rate": self.success_rate,
                           "tasks": [json.loads(t.to_json()) for t in self.tasks]}, indent=2)  # fmt: skip

    def write_tables(self) -> tuple[Path, Path]:
        for task in self.tasks:
            task.write_tables()
        stem = self.run / "eval" / self.suite
        stem.parent.mkdir(parents=True, exist_ok=True)
        lines = ["task,success_rate,std,successes,episodes"]
        md = [f"| {self.suite} | success rate | successes |", "| --- | --- | --- |"]
        for t in self.tasks:
            successes, episodes = sum(s.successes for s in t.per_seed), sum(s.episodes for s in t.per_seed)
            lines.append(f"{t.task},{t.success_rate:.4f},{t.std:.4f},{successes},{episodes}")
            md.append(f"| {t.task} | {t.success_rate:.1%} ± {t.std:.1%} | {successes}/{episodes} |")
        md.append(f"| mean over tasks | {self.success_rate:.1%} | |")
        stem.with_suffix(".csv").write_text("\n".join(lines) + "\n")
        stem.with_suffix(".md").write_text("\n".join(md) + "\n")
        return stem.with_suffix(".csv"), stem.with_suffix(".md")


def evaluate(
    run: str | Path,
    task_name: str,
    *,
    seeds: tuple[int, ...] = (0, 1, 2),
    episodes: int = 50,
    variant: str | None = None,
    max_steps: int = 400,
    remote: bool = False,
    router: str = DEFAULT_ROUTER,
    zenoh_config: str | None = None,
    progress: Callable[[int], None] = lambda n: None,
    stop: threading.Event | None = None,
) -> Evaluation:
    """``episodes`` rollouts per seed of the run's checkpoint (``run_checkpoint``: its best, else its latest) on
    ``task_name``; with ``remote`` against a ``reel robot`` running that task (through ``router``), else on a
    robot node in this process; until ``stop``."""
    stop = stop or threading.Event()
    run = Path(run)
    checkpoint = run_checkpoint(run)
    policy = ActorPolicy(load_actor(checkpoint))
    setup = RobotSetup(task_name, tuple(policy.spec.cameras), variant, policy.spec.robot, remote, router, zenoh_config)
    results = []
    with Rollouts(setup, policy, name=str(run)) as rollouts:
        for seed in seeds:
            torch.manual_seed(seed)
            out = run / "eval" / task_name / f"seed-{seed}"
            paths, successes, skills, succeeded, reasons = [], 0, [], [], []
            for i in range(episodes):
                if stop.is_set():
                    break
                reset_seed = seed * RESETS_PER_SEED + i
                extra = {"checkpoint": str(checkpoint), "eval_seed": str(seed), "variant": variant or ""}
                metadata = {"episode_id": new_episode_id(f"{_safe(task_name)}-eval-s{seed}-{i:03d}"), "extra": extra}
                rollout = rollouts.run(out, reset_seed, max_steps=max_steps, metadata=metadata)
                paths.append(rollout.path)
                successes += rollout.success
                skills.append(tuple(policy.skills_run))
                succeeded.append(bool(rollout.success))
                reasons.append(rollout.reason)
                progress(1)
            if paths:
                done = (tuple(skills), tuple(succeeded), tuple(reasons))
                results.append(SeedResult(seed, successes, len(paths), tuple(paths), *done))
    return Evaluation(run, task_name, variant, tuple(results), stop.is_set())


def evaluate_suite(run: str | Path, suite: str, **options) -> SuiteEvaluation:
    """``evaluate`` on every task of ``suite``, in the suite's order (a robot node in this process for each)."""
    if options.get("remote"):
        fix = "leave out --robot-remote"
        raise TaskSpecError(f"{suite} is a suite: its tasks need a robot each, in this process ({fix})")
    stop = options.get("stop") or threading.Event()
    tasks = []
    for task in suite_tasks(suite):
        if stop.is_set():
            break
        tasks.append(evaluate(run, task.name, **options))
    return SuiteEvaluation(Path(run), suite, tuple(tasks))


def _safe(name: str) -> str:
    return name.replace("/", "__")
