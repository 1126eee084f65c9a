"""The stepping core: one simulated robot, its clock, and the messages of each control period.

Everything that runs the simulated Panda goes through ``RobotLoop``: the robot node (which
hands the messages to Zenoh), and through it evaluation rollouts, ``reel debug --branch``
and recordings. So a rollout has the topics and types of a demonstration of the same task
with the same cameras, because the same code made both (ARCHITECTURE.md, "the robot loop").

A period applies the command (if any), republishes it on ``<robot>/action`` stamped when it
was applied (only if the safety filter took it: a rejected command was never applied),
simulates the period publishing joint states and gripper at the state rate,
and ends with the observation: camera frames, ``tf`` (base and cameras), TCP pose, object
states, task status and, last, the full simulator state. ``sim_state`` closes every
observation, so a subscriber that reads the robot's topics in order (one subscription on
``<robot>/**``) has the whole observation once its ``sim_state`` is there.

Timestamps are simulated time on a clock that starts at the caller's wall-clock start and
never goes back, not even across resets, so stamps from one robot are unique and ordered.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from google.protobuf.message import Message

from ..schemas.command import Command
from . import state_messages as msgs
from .env import EnvState, PandaEnv
from .safety import Verdict

#: Where each message of a period goes: (topic, message).
Emit = Callable[[str, Message], None]


class RobotLoop:
    def __init__(
        self,
        env: PandaEnv,
        emit: Emit,
        *,
        robot: str = "panda",
        cameras: tuple[str, ...] = (),
        jpeg: bool = True,
        state_hz: float = 100.0,
        clock_ns: int | None = None,
        segmentation: bool = False,
    ) -> None:
        self.env = env
        self.emit = emit
        self.robot = robot
        self.cameras = tuple(cameras)
        self.jpeg = jpeg
        self.segmentation = segmentation  # each camera's part ids beside its images
        self._per_state = max(1, round(env.config.physics_hz / state_hz))
        if env.substeps % self._per_state:
            raise ValueError(f"state_hz {state_hz} must divide the physics rate into whole control periods")
        self.dt_ns = round(1e9 / env.config.physics_hz)
        self.clock_ns = time.time_ns() if clock_ns is None else clock_ns
        self.obs_stamp = self.clock_ns  # the stamp of the latest observation: a command answering it carries it
        self.step_index = 0  # control steps since the episode began
        self.succeeded = False  # whether the latest observation's task status says the goal holds

    @property
    def period_ns(self) -> int:
        return self.env.substeps * self.dt_ns

    def reset(self, seed: int) -> None:
        """A new episode from the task's seeded reset; publishes its first state and observation."""
        self.env.reset(seed)
        self._begin()

    def restore(self, state: EnvState) -> None:
        """A new episode from an exact state (a recorded one, to branch from it)."""
        self.env.set_state(state)
        self.env.goal.remember_start(self.env.data)
        self._begin()

    def _begin(self) -> None:
        # The new episode's first samples get a stamp of their own: at the old clock they would share it with
        # the last samples of what came before, and a recorder starting at the reset's stamp would take both.
        self.clock_ns += self._per_state * self.dt_ns
        self.step_index = 0
        self._publish_state()
        self._publish_observation()

    def step(self, command: Command | None, *, obs_stamp: int | None = None, source: str = "policy") -> Verdict | None:
        """One control period: apply ``command`` (None holds the last targets), simulate, publish what happened.
        The safety filter's verdict on the command (false when rejected: the servos then hold too); None without
        one."""
        verdict = None
        if command is not None:
            verdict = self.env.apply(command)
            if verdict:
                stamp = self.obs_stamp if obs_stamp is None else obs_stamp
                action = command.to_action(stamp=self.clock_ns, obs_stamp=stamp, source=source)
                self.emit(f"{self.robot}/action", action)
        for _ in range(self.env.substeps // self._per_state):
            self.env.advance(self._per_state)
            self.clock_ns += self._per_state * self.dt_ns
            self._publish_state()
        self.step_index += 1
        self._publish_observation()
        return verdict

    def _put(self, stream: str, message: Message) -> None:
        self.emit(f"{self.robot}/{stream}", message)

    def _publish_state(self) -> None:
        self._put("joint_states", msgs.joint_states(self.env, self.clock_ns))
        self._put("gripper", msgs.gripper_state(self.env, self.clock_ns))

    def _publish_observation(self) -> None:
        stamp = self.obs_stamp = self.clock_ns
        frames = {camera: self.env.render(camera) for camera in self.cameras}
        self._put("tf", msgs.frame_transforms(self.env, frames, stamp))
        for camera, frame in frames.items():
            messages = msgs.camera_messages(self.robot, camera, frame, stamp, jpeg=self.jpeg,
                                            segmentation=self.segmentation)  # fmt: skip
            for topic, message in messages.items():
                self.emit(topic, message)
        self._put("ee_pose", msgs.ee_pose(self.env, stamp))
        self._put("object_states", msgs.object_states(self.env, stamp))
        status = msgs.task_status(self.env, stamp)
        self.succeeded = bool(status.success)  # type: ignore[attr-defined]
        self._put("task_status", status)
        self._put("sim_state", msgs.sim_state(self.env, stamp, self.step_index))  # last: it closes the observation
