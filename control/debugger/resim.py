"""Exact re-simulation: restore the first recorded state, re-apply the recorded actions, compare every step."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from .recorded import RecordedRun


@dataclass(frozen=True)
class StepDivergence:
    step: int  # index of the recorded state reached
    stamp: int
    ee_m: float  # TCP position, re-simulated vs recorded
    joints_rad: float  # largest arm joint difference
    objects_m: float  # largest object position difference

    @property
    def metres(self) -> float:
        return max(self.ee_m, self.objects_m)


@dataclass
class Resimulation:
    steps: list[StepDivergence]

    @property
    def max_divergence(self) -> float:
        """The largest position difference (TCP or object) over the run, in metres."""
        return max((s.metres for s in self.steps), default=0.0)

    @property
    def worst(self) -> StepDivergence | None:
        return max(self.steps, key=lambda s: s.metres, default=None)


def resimulate(run: RecordedRun, progress: Callable[[int], None] = lambda n: None) -> Resimulation:
    """From the first recorded state, apply each step's recorded actions and advance one control period, as the
    robot node did; compare with the next recorded state, and carry on from the re-simulated one (so divergence
    accumulates the way a replay's would)."""
    env = run.make_env()
    try:
        env.set_state(run.steps[0].state)
        arm = env.arm_qpos
        reference = mujoco.MjData(env.model)  # a recorded state, unpacked
        out = []
        for index, (step, recorded) in enumerate(zip(run.steps, run.steps[1:], strict=False), start=1):
            for command in step.actions:
                env.apply(command)
            env.advance(env.substeps)
            mujoco.mj_setState(env.model, reference, recorded.state.mujoco, mujoco.mjtState.mjSTATE_INTEGRATION)
            joints = float(np.max(np.abs(env.data.qpos[arm] - reference.qpos[arm])))
            ee = float(np.linalg.norm(env.tcp_pose()[:3, 3] - recorded.ee)) if recorded.ee is not None else 0.0
            poses = env.object_poses()
            objects = max(
                (
                    float(np.linalg.norm(poses[name][:3] - xyz))
                    for name, xyz in recorded.objects.items()
                    if name in poses
                ),
                default=0.0,
            )
            out.append(StepDivergence(index, recorded.stamp, ee, joints, objects))
            progress(1)
        return Resimulation(out)
    finally:
        env.close()
