"""Closed-loop evaluation: a trained policy driving the simulated robot through the same controller.

Each rollout is recorded as an episode (source ``policy``, with the policy's outputs) under
``<run>/eval/<task>/seed-<S>/``, so a failure can be viewed and re-simulated like any
demonstration. An evaluation seed fixes both the resets (``seed * 10000 + i`` for rollout
``i``) and the policy's sampling; the result is the success rate per seed and their mean
and standard deviation, written next to the run as CSV and Markdown.
"""

from __future__ import annotations

import collections
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from roboreel.control.controller import SPACES, Command
from roboreel.control.env import EnvConfig, PandaEnv
from roboreel.control.policy import Policy, load_policy
from roboreel.control.tasks.registry import get_task
from roboreel.control.tasks.variants import apply_variant
from roboreel.replay.rollout import record_rollout
from roboreel.schemas.episode_meta import EpisodeMetadata, new_episode_id

from .checkpoint import Checkpoint, load_checkpoint
from .data.features import live_low_dim

#: The action space of the recorded demonstrations the policies are trained on (the experts' and teleop's).
ACTION_SPACE = "ee_delta"
RESETS_PER_SEED = 10_000


class CheckpointPolicy:
    """A trained policy as the robot sees it: observations in (a window of them), controller commands out."""

    def __init__(self, checkpoint: Checkpoint) -> None:
        self.checkpoint = checkpoint
        self.spec = checkpoint.config.data
        self.history: collections.deque = collections.deque(maxlen=self.spec.history)
        action_dim = len(checkpoint.stats["action"].mean)
        if action_dim != SPACES[ACTION_SPACE] + 1:
            raise ValueError(f"the checkpoint's actions have {action_dim} values; {ACTION_SPACE} + gripper has 7")

    def reset(self) -> None:
        self.history.clear()

    def _frame(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        frame = {}
        for key in self.checkpoint.low_dims:
            value = live_low_dim(observation, key)
            frame[f"obs/{key}"] = self.checkpoint.stats.normalize(f"obs/{key}", np.asarray(value, dtype=np.float64))
        size = self.spec.image_size
        for camera in self.checkpoint.cameras:
            image = cv2.resize(observation[f"{camera}/rgb"], (size, size), interpolation=cv2.INTER_AREA)
            frame[f"image/{camera}"] = image.transpose(2, 0, 1)
        return frame

    @torch.no_grad()
    def act(self, observation: dict[str, np.ndarray]) -> Command:
        self.history.append(self._frame(observation))
        window = [self.history[0]] * (self.spec.history - len(self.history)) + list(self.history)
        batch = {k: torch.from_numpy(np.stack([f[k] for f in window]))[None] for k in window[0]}
        action = self.checkpoint.stats.denormalize("action", self.checkpoint.policy.act(batch)[0].numpy())
        return Command(ACTION_SPACE, np.asarray(action[:-1], dtype=float), float(np.clip(action[-1], -1, 1)))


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
        return CheckpointPolicy(load_checkpoint(latest_checkpoint(spec)))
    return load_policy(spec)


def latest_checkpoint(run: str | Path) -> Path:
    run = Path(run)
    latest = run / "latest"
    if latest.exists():
        return run / "checkpoints" / latest.read_text().strip()
    return run  # a checkpoint directory itself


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
    checkpoint = load_checkpoint(checkpoint_dir)
    policy = CheckpointPolicy(checkpoint)
    cameras = tuple(checkpoint.cameras)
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
