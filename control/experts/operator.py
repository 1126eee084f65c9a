"""The task's scripted expert as the operator of a recording session, through the same path a person uses.

It sees only what the robot node publishes: each ``sim_state`` is restored into a
private copy of the environment (the state is exact, so the copy is the robot), the
expert's next command is computed there, and the session sends it to the robot like any
device's command. The robot applies it at its next control step, so demonstrations
recorded this way carry the real latency of the loop. The episode ends when the
expert's plan is done (a success if the robot's task status says so) or a skill fails.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ...schemas.command import Command
from ...schemas.messages import MESSAGE_TYPES
from ...schemas.operator import Decision, Observation
from ..env import PandaEnv
from ..state_messages import env_state_from
from ..tasks.registry import get_task
from ..tasks.spec import TaskSpecError
from .context import SkillFailed
from .planner import ScriptedExpert

TeleopCommand = MESSAGE_TYPES["roboreel.TeleopCommand"]
#: Steps the expert keeps holding still after its plan, waiting for the robot's task status to confirm.
CONFIRM_STEPS = 5


class ExpertOperator:
    name = "scripted"
    source = "scripted"

    def __init__(self, task: str) -> None:
        self.env = PandaEnv(get_task(task))
        self.seed = 0
        self._commands: Iterator[Command] | None = None
        self._expert: ScriptedExpert | None = None
        self._plan_done = False
        self._confirmations = 0  # observations with a task status since the plan finished, none a success

    def begin(self, seed: int, info: dict) -> None:
        if info.get("task") and info["task"] != self.env.task.name:
            raise TaskSpecError(
                f"the robot runs task {info['task']!r}, the expert knows {self.env.task.name!r}: "
                "start the robot with the same --task"
            )
        self.seed = seed
        self._commands = None
        self._expert = None
        self._plan_done = False
        self._confirmations = 0

    def act(self, observation: Observation) -> Decision:
        self.env.set_state(env_state_from(observation.sim_state))
        if self._commands is None:  # the episode's first observation: the robot has just been reset
            self.env.goal.remember_start(self.env.data)
            self._expert = ScriptedExpert(self.env, np.random.default_rng(self.seed + 10_000))
            self._commands = self._expert.commands()
        if not self._plan_done:
            try:
                command = next(self._commands)
            except StopIteration:
                self._plan_done = True
            except SkillFailed as exc:
                return Decision(teleop=self._teleop(("failure",)), event="failure", reason=str(exc))
            else:
                budget = self._expert.budget()
                if observation.step >= budget:
                    return Decision(event="failure", reason=f"the expert ran out of steps ({budget})")
                return Decision(command, self._teleop((), command.gripper), skill=self._expert.skill)
        status = observation.task_status
        if status is None:
            return Decision()  # no verdict on this observation: the confirming steps count only those with one
        if status.success:  # type: ignore[attr-defined]
            return Decision(teleop=self._teleop(("success",)), event="success")
        self._confirmations += 1
        if self._confirmations >= CONFIRM_STEPS:
            return Decision(teleop=self._teleop(("failure",)), event="failure", reason="goal not reached")
        return Decision()

    @staticmethod
    def _teleop(buttons: tuple[str, ...], gripper: float = 0.0):
        return TeleopCommand(device="scripted", buttons=list(buttons), gripper=gripper)
