"""Closed-loop evaluation: a trained policy driving the simulated robot through the same controller.

Each rollout is recorded as an episode (source ``policy``, with the policy's outputs) under
``<run>/eval/<task>/seed-<S>/``, so a failure can be viewed and re-simulated like any
demonstration. An evaluation seed fixes both the resets (``seed * 10000 + i`` for rollout
``i``) and the policy's sampling; the result is the success rate per seed and their mean
and standard deviation, written next to the run as CSV and Markdown.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from roboreel.control.env import EnvConfig, PandaEnv
from roboreel.control.policy import Policy, load_policy
from roboreel.control.tasks.registry import get_task
from roboreel.control.tasks.variants import apply_variant
from roboreel.replay.rollout import record_rollout
from roboreel.schemas.command import Command
from roboreel.schemas.episode_meta import EpisodeMetadata, new_episode_id

from .acting import Actor, latest_checkpoint, load_actor
from .data.features import live_low_dim

RESETS_PER_SEED = 10_000


class CheckpointPolicy:
    """A trained actor driven by ``PandaEnv.observe()``'s dictionary, turned into the actor's frame."""

    def __init__(self, actor: Actor) -> None:
        self.actor = actor
        self.spec = actor.spec

    def reset(self) -> None:
        self.actor.reset()

    def act(self, observation: dict[str, np.ndarray]) -> Command:
        frame = {f"obs/{key}": live_low_dim(observation, key) for key in self.spec.obs_keys}
        size = self.spec.image_size
        for camera in self.spec.cameras:
            image = cv2.resize(observation[f"{camera}/rgb"], (size, size), interpolation=cv2.INTER_AREA)
            frame[f"image/{camera}"] = image
        action = self.actor.act(frame).action
        return Command(self.actor.action_space, action[:-1], float(np.clip(action[-1], -1, 1)))


@dataclass(frozen=True)
class SeedResult:
    seed: int
    successes: int
    episodes: int
    paths: tuple[Path, ...]

    @property
    def success_rate(self) -> float:
        return self.successes / self.episodes if self.episodes else 0.0


@dataclass(frozen=True)
class Evaluation:
    run: Path
    task: str
    variant: str | None
    per_seed: tuple[SeedResult, ...]

    @property
    def success_rate(self) -> float:
        return float(np.mean([s.success_rate for s in self.per_seed]))

    @property
    def std(self) -> float:
        return float(np.std([s.success_rate for s in self.per_seed]))

    def to_json(self) -> str:
        return json.dumps(
            {
                "task": self.task,
                "variant": self.variant,
                "run": str(self.run),
                "success_rate": self.success_rate,
                "std": self.std,
                "per_seed": [
                    {"seed": s.seed, "success_rate": s.success_rate, "successes": s.successes, "episodes": s.episodes}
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


def policy_from(spec: str) -> Policy:
    """A policy by name: a training run or checkpoint directory, else what ``control.policy.load_policy`` knows."""
    if Path(spec).is_dir():
        return CheckpointPolicy(load_actor(spec))
    return load_policy(spec)


def evaluate(
    run: str | Path,
    task_name: str,
    *,
    seeds: tuple[int, ...] = (0, 1, 2),
    episodes: int = 50,
    variant: str | None = None,
    max_steps: int = 400,
    progress: Callable[[int], None] = lambda n: None,
) -> Evaluation:
    run = Path(run)
    checkpoint_dir = latest_checkpoint(run)
    policy = CheckpointPolicy(load_actor(checkpoint_dir))
    cameras = tuple(policy.spec.cameras)
    results = []
    for seed in seeds:
        torch.manual_seed(seed)
        out = run / "eval" / task_name / f"seed-{seed}"
        paths, successes = [], 0
        for i in range(episodes):
            reset_seed = seed * RESETS_PER_SEED + i
            task, config = apply_variant(get_task(task_name), EnvConfig(cameras=cameras), variant, seed=reset_seed)
            env = PandaEnv(task, config)
            try:
                env.reset(reset_seed)
                metadata = EpisodeMetadata(
                    episode_id=new_episode_id(f"{task.name}-eval-s{seed}-{i:03d}"),
                    task_id=task.name,
                    language_instruction=task.language,
                    source="policy",
                    operator=str(run),
                    seed=reset_seed,
                    extra={"checkpoint": str(checkpoint_dir), "eval_seed": str(seed), "variant": variant or ""},
                )
                rollout = record_rollout(env, policy, out, metadata, start_stamp=time.time_ns(), max_steps=max_steps)
            finally:
                env.close()
            paths.append(rollout.path)
            successes += rollout.success
            progress(1)
        results.append(SeedResult(seed, successes, episodes, tuple(paths)))
    return Evaluation(run, task_name, variant, tuple(results))
