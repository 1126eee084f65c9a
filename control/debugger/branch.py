"""Branching: the exact simulator state at a recorded step, then a policy in closed loop, recorded as an episode.

The branch runs on the nodes every rollout uses (``control.rollouts``): a robot node restored
to the recorded state, the policy node in lock-step with it, a recorder. It is an episode
like any other (source ``policy``), linked to its parent by ``parent_episode_id`` and
``extra["branch_step"]``; its timeline continues the parent's at the branch point, so both
line up in ``reel view``.
"""

from __future__ import annotations

from pathlib import Path

from ...schemas.episode_meta import new_episode_id
from ..policy import Policy
from ..robot_node import clock_before
from ..rollouts import RobotSetup, Rollout, Rollouts
from ..state_messages import state_message
from .recorded import RecordedRun


def branch(
    run: RecordedRun, step: int, policy: Policy, out_dir: str | Path, *, policy_name: str = "", max_steps: int = 200
) -> Rollout:
    start = run.step_at(step)
    parent = run.metadata.episode_id if run.metadata else run.path.name.removesuffix(".mcap")
    metadata = {
        "episode_id": new_episode_id(f"{parent}-branch{step}"),
        "parent_episode_id": parent,
        "extra": {"branch_step": str(step), "policy": policy_name},
    }
    seed = run.metadata.seed if run.metadata else 0
    setup = RobotSetup(run.task.name, robot=run.robot, clock_ns=clock_before(start.stamp))
    with Rollouts(setup, policy, task=run.task, name=policy_name) as rollouts:
        state = state_message(start.state, start.stamp)
        return rollouts.run(out_dir, seed, max_steps=max_steps, metadata=metadata, restore=state)
