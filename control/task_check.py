"""``reel task check``'s engine: reset a task under many seeds and read every init and goal predicate.

An init predicate false after a reset means the layout sampler placed something where the task says it is not,
so demonstrations recorded from that reset start wrong. It lives beside ``env`` rather than in ``tasks`` because
it runs the environment, which is built from tasks (``tasks`` may not import it back).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from .env import EnvConfig, PandaEnv
from .tasks.spec import TaskSpec
from .tasks.variants import apply_variant


@dataclass(frozen=True)
class ResetCheck:
    seed: int
    init: dict[str, bool]
    goal: dict[str, bool]


@dataclass
class TaskCheck:
    task: str
    seeds: int
    resets: list[ResetCheck] = field(default_factory=list)

    @property
    def init_failures(self) -> int:
        """Resets after which some init predicate was false."""
        return sum(not all(r.init.values()) for r in self.resets)


def check_task(
    spec: TaskSpec, seeds: int, variant: str | None = None, on_reset: Callable[[], None] | None = None
) -> TaskCheck:
    """Reset ``spec`` (with ``variant``) under seeds 0..``seeds``-1; ``on_reset()`` after each (progress)."""
    task, config = apply_variant(spec, EnvConfig(), variant)
    env = PandaEnv(task, config)
    check = TaskCheck(spec.name, seeds)
    try:
        for seed in range(seeds):
            env.reset(seed)
            check.resets.append(ResetCheck(seed, env.init_values(), env.goal_values()))
            if on_reset is not None:
                on_reset()
    finally:
        env.close()
    return check
