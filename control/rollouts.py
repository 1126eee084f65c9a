"""Closed-loop rollouts of a policy, each recorded as an episode: the nodes every other run uses, wired together.

A rollout is a recording like any other: a robot node (in this process, on an in-process
session, or a ``reel robot`` elsewhere, through the router), a policy node commanding it in
lock-step, a recorder node writing what the robot publishes, and a recording session whose
operator only judges (``Witness``). The robot stops at the episode's bound (success, or the
step budget), so a rollout ends exactly there however fast the policy answers. Evaluation
(``learn.evaluate``) and ``reel debug --branch`` both run on this; a rollout episode has the
topics of a demonstration recorded with the same cameras, because the same nodes made it.
"""

from __future__ import annotations

import dataclasses
import json
import threading
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import zenoh
from google.protobuf.message import Message

from ..recorder.recorder_node import RecorderNode
from ..recorder.session import EpisodeResult, RecordingSession, SessionConfig
from ..schemas.operator import Decision, Observation
from ..schemas.transport import DEFAULT_ROUTER, TransportError, call, node_session, open_session
from .policy import Policy, PolicyError
from .policy_node import PolicyNode
from .robot_node import RobotNode, RobotNodeConfig
from .tasks.spec import TaskSpec

#: Seconds the robot's ``info`` service may take: one just started in this process is still building its scene; a
#: remote one that does not answer sooner is not there.
INFO_TIMEOUT = 60.0
REMOTE_TIMEOUT = 10.0


class Witness:
    """The operator of a rollout: it commands nothing (the policy node does) and ends the episode on success."""

    name = "evaluation"
    source = "policy"
    answers = False

    def begin(self, seed: int, info: dict) -> None:
        pass

    def act(self, observation: Observation) -> Decision:
        status = observation.task_status
        if status is not None and status.success:  # type: ignore[attr-defined]
            return Decision(event="success")
        return Decision()


@dataclass(frozen=True)
class Rollout:
    path: Path
    steps: int
    success: bool
    reason: str


@dataclass(frozen=True)
class RobotSetup:
    """Where the robot is: ``task`` in this process (``remote=False``), or a ``reel robot`` through ``router``."""

    task: str
    cameras: tuple[str, ...] = ()
    variant: str | None = None
    robot: str = "panda"
    remote: bool = False
    router: str = DEFAULT_ROUTER
    zenoh_config: str | None = None
    image_size: int = 128
    clock_ns: int | None = None  # in-process: where the robot's clock starts (a branch continues its parent's)
    segmentation: bool = False  # the cameras' part ids beside their images (what video imitation localizes by)


class Rollouts:
    """One robot and one policy node; ``run`` records one rollout into a folder."""

    def __init__(self, setup: RobotSetup, policy: Policy, *, task: TaskSpec | None = None, name: str = "") -> None:
        self.setup = setup
        self._stack = ExitStack()
        self._recorders: dict[Path, RecordingSession] = {}
        self._name = name
        try:
            self._session = self._open_session()
            if not setup.remote:
                self._start_robot(task)
            self.robot_info = self._robot_info()
            self.policy_node = PolicyNode(self._session, policy, robot=setup.robot)
            self._stack.callback(self.policy_node.close)
        except BaseException:
            self._stack.close()
            raise

    def _open_session(self) -> zenoh.Session:
        setup = self.setup
        if setup.remote:
            session = node_session(setup.zenoh_config, setup.router)
        else:
            session = open_session(config_file=setup.zenoh_config)
        self._stack.callback(session.close)
        return session

    def _start_robot(self, task: TaskSpec | None) -> None:
        s = self.setup
        config = RobotNodeConfig(task=s.task, robot=s.robot, cameras=s.cameras, image_size=s.image_size, speed=0.0,
                                 variant=s.variant, clock_ns=s.clock_ns, wait_for_reset=True,
                                 segmentation=s.segmentation)  # fmt: skip
        robot = RobotNode(self._session, config, task)
        stop = threading.Event()
        thread = threading.Thread(target=robot.run, args=(stop,), name="robot", daemon=True)
        thread.start()
        self._stack.callback(robot.close)
        self._stack.callback(thread.join, 10)
        self._stack.callback(stop.set)
        self.robot = robot

    def _robot_info(self) -> dict:
        s = self.setup
        try:
            timeout = REMOTE_TIMEOUT if s.remote else INFO_TIMEOUT
            info = json.loads(call(self._session, f"{s.robot}/service/info", b"{}", timeout=timeout))
        except TransportError as exc:
            if not s.remote:
                raise
            fix = f"start `reel router` and `reel robot --task {s.task}`"
            raise TransportError(f"no robot {s.robot} answers through {s.router} ({exc}): {fix}") from exc
        if s.remote and info["task"] != s.task and not s.task.endswith((".bddl", ".yaml", ".toml")):
            raise TransportError(f"the robot {s.robot} at {s.router} runs {info['task']!r}, not {s.task!r}: start it "
                                 f"with `reel robot --task {s.task}`")  # fmt: skip
        missing = [c for c in s.cameras if c not in info.get("cameras", [])]
        if missing:
            raise TransportError(f"the robot {s.robot} publishes no {', '.join(missing)} camera, which the policy "
                                 f"sees: start it with `reel robot --cameras {','.join(s.cameras)}`")  # fmt: skip
        return info

    def _recording(self, out: Path) -> RecordingSession:
        if out not in self._recorders:
            recorder = RecorderNode(self._session, out, (f"{self.setup.robot}/**",))
            self._stack.callback(recorder.close)
            config = SessionConfig(self.setup.task, 1, robot=self.setup.robot, operator_name=self._name)
            session = RecordingSession(self._session, recorder, Witness(), config)
            self._stack.callback(session.close)
            self._recorders[out] = session
        return self._recorders[out]

    def run(
        self,
        out: str | Path,
        seed: int,
        *,
        max_steps: int,
        metadata: dict | None = None,
        restore: Message | None = None,
    ) -> Rollout:
        """One rollout from the reset with ``seed`` (or from the exact state ``restore``), recorded into ``out``."""
        session = self._recording(Path(out))
        session.config = dataclasses.replace(session.config, max_steps=max_steps)
        failures = self.policy_node.stats.failures
        result: EpisodeResult = session.record_episode(seed, restore=restore, metadata=metadata)
        stats = self.policy_node.stats
        if stats.failures > failures:  # the robot held still where the policy failed: not a rollout of this policy
            raise PolicyError(f"the policy could not answer {stats.failures - failures} observations of "
                              f"{result.path}: {stats.last_error}")  # fmt: skip
        return Rollout(Path(result.path or ""), result.steps, result.outcome == "success", result.reason)

    def close(self) -> None:
        self._stack.close()

    def __enter__(self) -> Rollouts:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
