"""Which skills a LOTUS run's kept models ran on the earlier tasks, read from their recorded rollouts.

LOTUS keeps an earlier task by leaving the skills it was taught with alone; it forgets it when
those skills are fine-tuned away or when the meta-controller, asked for the earlier task, picks
a skill opened after it (a new task's, never shown for this one). The success matrix cannot
tell the two apart; the rollouts can: every evaluation's rollouts are recorded episodes whose
policy output names the skill each step ran. Here each kept model's rollouts of each earlier
task are split into those that ran only the skills open when the task was learned and those
that reached for a later one, with each group's successes.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.index import scan

from ..errors import ConfigError
from .run import kept_checkpoint


@dataclass(frozen=True)
class Rollout:
    success: bool
    skills: tuple[int, ...]  # the skills it ran, each once, in the order it first ran them


@dataclass(frozen=True)
class TaskUsage:
    stage: int  # the stage whose kept model ran the rollouts
    task: str
    learned: int  # the stage the task was learned in
    opened: int  # the skills open when it was learned: skills 0..opened-1
    rollouts: tuple[Rollout, ...]

    def later(self) -> list[Rollout]:
        """The rollouts that ran a skill opened after the task was learned."""
        return [r for r in self.rollouts if any(k >= self.opened for k in r.skills)]

    def earlier_only(self) -> list[Rollout]:
        return [r for r in self.rollouts if all(k < self.opened for k in r.skills)]


def read_rollout(path: Path, robot: str, outcome: str) -> Rollout:
    """The skills a recorded rollout ran (its ``<robot>/policy_output``) and whether it succeeded."""
    with EpisodeReader(path) as reader:
        ran = reader.to_polars(f"{robot}/policy_output")["skill_index"].to_list()
    return Rollout(outcome == "success", tuple(dict.fromkeys(int(k) for k in ran)))


def usage(run: Path) -> list[TaskUsage]:
    """Every later stage's kept model's rollouts of every earlier task of the LOTUS run in folder ``run``."""
    results = run / "results.json"
    if not results.exists():
        raise ConfigError(f"{run} holds no results.json: give the folder of a `reel lifelong` run (DIR/ALGO/seed-S)")
    saved = json.loads(results.read_text())
    stages, seed = saved["stages"], saved.get("protocol", {}).get("seed", 0)
    learned = {task: s for s, stage in enumerate(stages, start=1) for task in stage["tasks"]}
    sizes = saved.get("skills")  # the library's size after each stage, as the run wrote it
    if not sizes:
        raise ConfigError(f"{results} holds no skill library's sizes: only a LOTUS run (lotus, lotus_frozen) has one")
    found = []
    for s, stage in enumerate(stages, start=1):
        kept = kept_checkpoint(run / f"stage-{s}")
        for task in stage["after"]:
            index = scan(kept / "eval" / task / f"seed-{seed}")  # learn.evaluate's folder of the run's seed
            rollouts = tuple(read_rollout(Path(row["path"]), row["robot"], row["outcome"])
                             for row in sorted(index.iter_rows(named=True), key=lambda r: r["path"]))  # fmt: skip
            found.append(TaskUsage(s, task, learned[task], sizes[learned[task] - 1], rollouts))
    return found
