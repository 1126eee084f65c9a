"""Branching: the exact simulator state at a recorded step, then a policy in closed loop, recorded as an episode.

The branch is an episode like any other (source ``policy``), linked to its parent by
``parent_episode_id`` and ``extra["branch_step"]``; its timeline continues the parent's at
the branch point, so both line up in ``reel view``. It is written with the same topics a
robot node publishes, by the same message builders.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from roboreel.control import state_messages as msgs
from roboreel.control.policy import Policy
from roboreel.recorder.episode_writer import EpisodeWriter
from roboreel.schemas.episode_meta import EpisodeMetadata, new_episode_id

from .recorded import RecordedRun

#: Joint states per control step, as the robot node publishes them (100 Hz at 20 Hz control).
STATES_PER_STEP = 5


@dataclass(frozen=True)
class Branch:
    path: Path
    steps: int
    success: bool


def branch(
    run: RecordedRun,
    step: int,
    policy: Policy,
    out_dir: str | Path,
    *,
    policy_name: str = "",
    max_steps: int = 200,
    progress: Callable[[int], None] = lambda n: None,
) -> Branch:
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
    writer = EpisodeWriter(out_dir, metadata)
    prefix, clock = run.robot, start.stamp
    builders = {
        "joint_states": msgs.joint_states,
        "gripper": msgs.gripper_state,
        "ee_pose": msgs.ee_pose,
        "object_states": msgs.object_states,
        "task_status": msgs.task_status,
        "sim_state": msgs.sim_state,
        "tf": lambda env, stamp: msgs.frame_transforms(env, {}, stamp),
    }

    def publish(streams: tuple[str, ...]) -> None:
        for stream in streams:
            writer.write(f"{prefix}/{stream}", builders[stream](env, clock), log_time=clock)

    taken = 0
    try:
        for name, (media_type, data) in run.attachments.items():
            writer.attach(name, data, media_type)
        env.set_state(start.state)
        policy.reset()
        period = round(env.model.opt.timestep * 1e9) * env.substeps // STATES_PER_STEP
        publish(tuple(builders))
        while taken < max_steps and not env.success():
            command = policy.act(env.observe())
            env.apply(command)
            writer.write(f"{prefix}/action", msgs.action(command, clock, clock, "policy"), log_time=clock)
            for substep in range(1, STATES_PER_STEP + 1):
                env.advance(env.substeps // STATES_PER_STEP)
                clock += period
                publish(tuple(builders) if substep == STATES_PER_STEP else ("joint_states", "gripper"))
            taken += 1
            progress(1)
        success = env.success()
    except BaseException as exc:  # what was simulated is kept, labelled
        writer.close("unknown", reason=f"the branch stopped after {taken} steps: {type(exc).__name__}: {exc}")
        raise
    finally:
        env.close()
    reason = "goal reached" if success else f"goal not reached in {taken} steps"
    return Branch(writer.close("success" if success else "failure", reason=reason), taken, success)
