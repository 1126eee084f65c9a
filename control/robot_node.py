"""The simulated Panda as a Zenoh node: the same topics a real robot driver publishes (DESIGN.md section 6).

From the moment it starts, the node runs the simulation in real time (or ``speed`` times
faster), holding its pose until commanded. Each control period (20 Hz) it applies the
latest command received on ``<robot>/command`` (an ``Action`` whose ``obs_stamp`` names
the observation it answers) and republishes it on ``<robot>/action``; at the state rate
(100 Hz) it publishes joint states and the gripper; after each control period the TCP
pose, object poses, task status, the full simulator state and the cameras. Services
(Zenoh queryables) reset the task with a seed, return the exact state, and describe the
node (task, model XML) so a recorder can attach what is needed to re-simulate.

Timestamps are simulated time on a clock that starts at the node's wall-clock start and
never goes back, not even across resets, so stamps from one node are unique and ordered.
"""

from __future__ import annotations

import json
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import zenoh
from google.protobuf.message import Message

from ..schemas.codec import to_ns
from ..schemas.transport import Publishers, Received, SchemaService, Service, Subscriber
from . import state_messages as msgs
from .env import EnvConfig, PandaEnv
from .tasks.loader import dump_yaml
from .tasks.registry import get_task

#: Seconds a service request waits for the loop (which answers between control steps, after its first reset).
ANSWER_TIMEOUT = 120.0


@dataclass(frozen=True)
class RobotNodeConfig:
    task: str
    robot: str = "panda"
    cameras: tuple[str, ...] = ()
    image_size: int = 128
    jpeg: bool = True
    state_hz: float = 100.0
    speed: float = 1.0  # simulated seconds per wall-clock second; 0 runs as fast as the machine allows
    seed: int = 0


@dataclass
class RobotNodeStats:
    control_steps: int = 0
    commands_applied: int = 0
    commands_rejected: int = 0  # by the safety filter (NaN, ...): counted, never applied
    commands_malformed: int = 0  # wrong space or length: the message names the problem
    late_steps: int = 0  # control periods the machine could not keep up with real time
    last_error: str = ""
    resets: int = 0


@dataclass
class _Request:
    kind: str
    payload: dict
    done: threading.Event = field(default_factory=threading.Event)
    reply: bytes = b""
    error: str = ""


class RobotNode:
    """Runs one ``PandaEnv`` behind Zenoh topics; ``run`` blocks until ``stop`` is set."""

    def __init__(self, session: zenoh.Session, config: RobotNodeConfig) -> None:
        self.config = config
        self.env = PandaEnv(get_task(config.task), EnvConfig(cameras=(), image_size=config.image_size))
        self.stats = RobotNodeStats()
        self.prefix = config.robot
        substeps = self.env.substeps
        self._per_state = max(1, round(self.env.config.physics_hz / config.state_hz))
        if substeps % self._per_state:
            raise ValueError(f"state_hz {config.state_hz} must divide the physics rate into whole control periods")
        self._dt_ns = round(1e9 / self.env.config.physics_hz)
        self._publishers = Publishers(session)
        self._latest: Received | None = None
        self._applied_seq: tuple[bytes | None, int | None] = (None, None)
        self._lock = threading.Lock()
        self._requests: queue.Queue[_Request] = queue.Queue()
        self._subscriber = Subscriber(session, f"{self.prefix}/command", self._on_command, queue_size=64)
        self._services = [
            Service(session, f"{self.prefix}/service/{name}", self._service(name))
            for name in ("reset", "state", "info")
        ]
        self._schemas = SchemaService(session)  # so clients without our code can decode what the node publishes
        self.clock_ns = time.time_ns()
        self.obs_stamp = self.clock_ns
        self.failure: BaseException | None = None  # what stopped the loop, if it stopped on an error

    # --- inputs ----------------------------------------------------------------------------
    def _on_command(self, received: Received) -> None:
        with self._lock:
            self._latest = received

    def _service(self, kind: str) -> Callable[[bytes], bytes]:
        def handle(payload: bytes) -> bytes:
            if self.failure is not None:
                raise RuntimeError(f"the robot node stopped: {self.stats.last_error}")
            request = _Request(kind, json.loads(payload) if payload else {})
            self._requests.put(request)
            if not request.done.wait(timeout=ANSWER_TIMEOUT):
                raise TimeoutError(f"the robot node did not answer {kind} within {ANSWER_TIMEOUT:.0f} s")
            if request.error:
                raise RuntimeError(request.error)
            return request.reply

        return handle

    def _answer(self, request: _Request) -> None:
        try:
            if request.kind == "reset":
                self._reset(int(request.payload.get("seed", 0)))
                reply = {"stamp_ns": self.obs_stamp, "init": self.env.init_values(), "task": self.env.task.name}
                request.reply = json.dumps(reply).encode()
            elif request.kind == "state":
                request.reply = msgs.sim_state(self.env, self.obs_stamp).SerializeToString()
            else:
                request.reply = json.dumps(self.describe()).encode()
        except Exception as exc:  # the caller hears why instead of waiting for a timeout
            request.error = f"{type(exc).__name__}: {exc}"
        request.done.set()

    def describe(self) -> dict:
        task = self.env.task
        return {
            "robot": self.prefix,
            "task": task.name,
            "language": task.language,
            "task_source": task.source,
            "control_hz": self.env.config.control_hz,
            "state_hz": self.config.state_hz,
            "cameras": list(self.config.cameras),
            "model_xml": self.env.scene.xml,
            "task_yaml": dump_yaml(task),
            "stamp_ns": self.obs_stamp,
        }

    # --- the loop --------------------------------------------------------------------------
    def _reset(self, seed: int) -> None:
        self.env.reset(seed)
        # The new episode's first samples get a stamp of their own: at the old clock they would share it with
        # the last samples of what was reset, and a recorder starting at the reset's stamp would take both.
        self.clock_ns += self._per_state * self._dt_ns
        with self._lock:
            self._latest = None  # a command for the previous episode must not move the new one
        self.stats.resets += 1
        self._publish_state()
        self._publish_observation()

    def run(self, stop: threading.Event) -> None:
        """Reset with the configured seed, then step in real time (scaled by ``speed``) until ``stop`` is set,
        answering services between steps. Everything that renders runs here: a GL context belongs to the thread
        that made it."""
        try:
            self._reset(self.config.seed)
            self._loop(stop)
        except BaseException as exc:
            self.failure = exc
            self.stats.last_error = f"{type(exc).__name__}: {exc}"
            while not self._requests.empty():  # callers waiting on a service hear why instead of timing out
                request = self._requests.get()
                request.error = f"the robot node stopped: {self.stats.last_error}"
                request.done.set()
            raise
        finally:
            self.env.close()  # the renderer, from the thread that made its context

    def _loop(self, stop: threading.Event) -> None:
        period_ns = self.env.substeps * self._dt_ns
        wall0, sim0 = time.monotonic_ns(), self.clock_ns
        while not stop.is_set():
            while not self._requests.empty():
                self._answer(self._requests.get())
                wall0, sim0 = time.monotonic_ns(), self.clock_ns  # a reset takes time: do not rush to catch up
            self.step()
            if self.config.speed > 0:
                due = wall0 + (self.clock_ns - sim0) / self.config.speed
                wait = due - time.monotonic_ns()
                if wait > 0:
                    stop.wait(wait / 1e9)
                elif -wait > period_ns:
                    self.stats.late_steps += 1

    def step(self) -> None:
        """One control period: apply the newest command (if any), simulate it, publish what happened."""
        self._apply_latest_command()
        for _ in range(self.env.substeps // self._per_state):
            self.env.advance(self._per_state)
            self.clock_ns += self._per_state * self._dt_ns
            self._publish_state()
        self.stats.control_steps += 1
        self._publish_observation()

    def _apply_latest_command(self) -> None:
        with self._lock:
            received = self._latest
        if received is None or (received.publisher, received.seq) == self._applied_seq:
            return  # nothing new: the servos keep holding the last targets
        self._applied_seq = (received.publisher, received.seq)
        message = received.message
        try:
            command = msgs.command_from(message)
        except ValueError as exc:
            self.stats.commands_malformed += 1
            self.stats.last_error = f"{received.topic}: {exc}"
            return
        if self.env.apply(command):
            self.stats.commands_applied += 1
        else:
            self.stats.commands_rejected += 1
        obs_stamp = to_ns(message.obs_stamp)  # type: ignore[union-attr]
        source = message.source or "teleop"  # type: ignore[union-attr]
        self._put("action", msgs.action(command, self.clock_ns, obs_stamp, source))

    def _publish_state(self) -> None:
        self._put("joint_states", msgs.joint_states(self.env, self.clock_ns))
        self._put("gripper", msgs.gripper_state(self.env, self.clock_ns))

    def _publish_observation(self) -> None:
        stamp = self.obs_stamp = self.clock_ns
        self._put("ee_pose", msgs.ee_pose(self.env, stamp))
        self._put("object_states", msgs.object_states(self.env, stamp))
        self._put("task_status", msgs.task_status(self.env, stamp))
        self._put("sim_state", msgs.sim_state(self.env, stamp))
        frames = {camera: self.env.render(camera) for camera in self.config.cameras}
        self._put("tf", msgs.frame_transforms(self.env, frames, stamp))
        for camera, frame in frames.items():
            for topic, message in msgs.camera_messages(
                self.prefix, camera, frame, stamp, jpeg=self.config.jpeg
            ).items():
                self._publishers.put(topic, message)

    def _put(self, stream: str, message: Message) -> None:
        self._publishers.put(f"{self.prefix}/{stream}", message)

    def close(self) -> None:
        self._subscriber.close()
        for service in self._services:
            service.close()
        self._schemas.close()
        self._publishers.close()
        self.env.close()
