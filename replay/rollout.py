"""A policy in closed loop on the simulated robot, recorded as an episode (DESIGN.md section 7).

Used by ``reel debug --branch`` (from a recorded state) and by evaluation (from a seeded
reset). The episode has the topics a robot node publishes, written by the same message
builders, plus each step's ``<robot>/action`` and ``<robot>/policy_output``, so a rollout
can be viewed, re-simulated and debugged like a demonstration.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from roboreel.control import state_messages as msgs
from roboreel.control.env import PandaEnv
from roboreel.control.policy import Policy
from roboreel.recorder.episode_writer import EpisodeWriter
from roboreel.schemas import builders
from roboreel.schemas.episode_meta import EpisodeMetadata
from roboreel.schemas.messages import MESSAGE_TYPES

PolicyOutput = MESSAGE_TYPES["roboreel.PolicyOutput"]
#: Joint states per control step, as the robot node publishes them (100 Hz at 20 Hz control).
STATES_PER_STEP = 5


@dataclass(frozen=True)
class Rollout:
    path: Path
    steps: int
    success: bool


def record_rollout(
    env: PandaEnv,
    policy: Policy,
    out_dir: str | Path,
    metadata: EpisodeMetadata,
    *,
    start_stamp: int,
    attachments: dict[str, tuple[str, bytes]] | None = None,
    robot: str = "panda",
    max_steps: int = 200,
    progress: Callable[[int], None] = lambda n: None,
) -> Rollout:
    """Run ``policy`` from the environment's current state until success or ``max_steps``; the episode is kept
    whatever happens (an exception closes it as ``unknown`` with the reason)."""
    writer = EpisodeWriter(out_dir, metadata)
    clock = start_stamp
    builders_by_stream = {
        "joint_states": msgs.joint_states,
        "gripper": msgs.gripper_state,
        "ee_pose": msgs.ee_pose,
        "object_states": msgs.object_states,
        "task_status": msgs.task_status,
        "sim_state": msgs.sim_state,
        "tf": lambda env, stamp: msgs.frame_transforms(env, {}, stamp),
    }

    def publish(streams) -> None:
        for stream in streams:
            writer.write(f"{robot}/{stream}", builders_by_stream[stream](env, clock), log_time=clock)

    taken = 0
    try:
        for name, (media_type, data) in (attachments or {}).items():
            writer.attach(name, data, media_type)
        policy.reset()
        period = round(env.model.opt.timestep * 1e9) * env.substeps // STATES_PER_STEP
        publish(builders_by_stream)
        while taken < max_steps and not env.success():
            command = policy.act(env.observe())
            env.apply(command)
            action = command.to_action(stamp=clock, obs_stamp=clock, source="policy")
            output = PolicyOutput(skill_index=-1)
            output.action.CopyFrom(action)
            output.obs_stamp.CopyFrom(action.obs_stamp)
            writer.write(f"{robot}/action", action, log_time=clock)
            writer.write(f"{robot}/policy_output", builders.stamped(output, clock), log_time=clock)
            for substep in range(1, STATES_PER_STEP + 1):
                env.advance(env.substeps // STATES_PER_STEP)
                clock += period
                publish(builders_by_stream if substep == STATES_PER_STEP else ("joint_states", "gripper"))
            taken += 1
            progress(1)
        success = env.success()
    except BaseException as exc:  # what was simulated is kept, labelled
        writer.close("unknown", reason=f"the rollout stopped after {taken} steps: {type(exc).__name__}: {exc}")
        raise
    reason = "goal reached" if success else f"goal not reached in {taken} steps"
    return Rollout(writer.close("success" if success else "failure", reason=reason), taken, success)
