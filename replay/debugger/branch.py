"""Branching: the exact simulator state at a recorded step, then a policy in closed loop, recorded as an episode.

The branch is an episode like any other (source ``policy``), linked to its parent by
``parent_episode_id`` and ``extra["branch_step"]``; its timeline continues the parent's at
the branch point, so both line up in ``reel view``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from roboreel.control.policy import Policy
from roboreel.schemas.episode_meta import EpisodeMetadata, new_episode_id

from ..rollout import Rollout, record_rollout
from .recorded import RecordedRun


def branch(
    run: RecordedRun,
    step: int,
    policy: Policy,
    out_dir: str | Path,
    *,
    policy_name: str = "",
    max_steps: int = 200,
    progress: Callable[[int], None] = lambda n: None,
) -> Rollout:
    start = run.step_at(step)
    parent = run.metadata.episode_id if run.metadata else run.path.name.removesuffix(".mcap")
    metadata = EpisodeMetadata(
        episode_id=new_episode_id(f"{parent}-branch{step}"),
        task_id=run.metadata.task_id if run.metadata else run.task.name,
        language_instruction=run.metadata.language_instruction if run.metadata else run.task.language,
        robot=run.robot,
        source="policy",
        operator=policy_name,
        seed=run.metadata.seed if run.metadata else 0,
        parent_episode_id=parent,
        extra={"branch_step": str(step), "policy": policy_name},
    )
    env = run.make_env()
    try:
        env.set_state(start.state)
        return record_rollout(
            env, policy, out_dir, metadata, start_stamp=start.stamp, attachments=run.attachments, robot=run.robot,
            max_steps=max_steps, progress=progress,
        )  # fmt: skip
    finally:
        env.close()
