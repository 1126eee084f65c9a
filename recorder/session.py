"""A recording session: episode after episode of an operator driving a robot node, written by a recorder node.

Everything goes through Zenoh, so the robot may run in this process or on another
machine: the session resets the robot through its ``reset`` service, reads what to
attach (model XML, task) from its ``info`` service, waits for each new observation
(``<robot>/sim_state`` and ``<robot>/task_status``), asks the operator for a decision
and publishes the command on ``<robot>/command`` with the observation's stamp as its
``obs_stamp``. The operator may be a person behind a device, the task's scripted
expert, or an earlier episode; whatever it is, it answers the ``Operator`` protocol.
The operator ends an episode: success, failure, discard (deleted), or the step budget
runs out (a failure, kept and labelled).

The session is the robot's commander (ARCHITECTURE.md, lock-step): it declares a liveliness
token the robot sees, and answers every observation, with the operator's command or with a
``hold``, so the robot steps as soon as the answer is there and never before. An operator
that only judges (``answers = False``: an evaluation, where a policy node commands the robot)
makes the session a witness instead: it neither declares a token nor sends anything, and
counts the robot's own steps.

A robot whose control loop dies says why on ``<robot>/log`` (a ``robot/stopped`` line) and in
its services' answers; the session then closes the episode as ``unknown`` with that reason
and raises ``RobotStopped``, at once or, if the line never came, once the robot falls silent.

A requested stop (``stop``: SIGTERM and the like, ``cli.stopping``) ends the episode at the next
step, closed as ``unknown`` with the stop's reason ("stopped by SIGTERM"): what was recorded is
intact, only its outcome was never decided.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import re
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import zenoh
from google.protobuf.message import Message

from ..schemas import codec, skills
from ..schemas.command import LABEL_TOPIC, ROBOT_STOPPED, Command, commander_key, hold
from ..schemas.episode_meta import EpisodeMetadata
from ..schemas.operator import Observation, Operator
from ..schemas.transport import AwakeTimer, Publishers, Received, Subscriber, TransportError, call
from .perturbation import Perturbation, Perturber
from .recorder_node import EpisodeCounts, RecorderNode

#: Seconds a robot service (reset, info) may take: a node just started may still be importing and building its scene.
SERVICE_TIMEOUT = 120.0
#: Seconds an observation waits for its task status, which travels on a topic of its own.
STATUS_GRACE = 0.1
#: Seconds the session waits for the robot to see it as its commander (a liveliness token takes a moment to travel).
ATTACH_TIMEOUT = 5.0
#: Seconds a silent robot's info service is given to say whether its loop stopped.
STOPPED_ASK_TIMEOUT = 2.0


class RobotStopped(TransportError):
    """The robot node's control loop died; the message is its reason. The episode was closed as ``unknown``."""


@dataclass(frozen=True)
class SessionConfig:
    task: str
    episodes: int
    seed: int = 0
    robot: str = "panda"
    max_steps: int = 2000  # per episode; running out is a failure
    operator_name: str = ""
    observation_timeout: float = 5.0  # s without a new observation: the robot is gone
    perturbation: Perturbation = field(default_factory=Perturbation)  # noise on executed commands; none by default


@dataclass
class EpisodeResult:
    episode_id: str
    seed: int
    outcome: str
    steps: int
    seconds: float
    path: str | None  # None when discarded
    counts: EpisodeCounts = field(default_factory=EpisodeCounts)
    reason: str = ""


class StopRequest(Protocol):
    """A requested stop, as ``cli.stopping.StopRequest`` is: set once asked for, with why."""

    reason: str

    def is_set(self) -> bool: ...


#: Seconds between looks at a requested stop while the session waits for an observation.
STOP_POLL = 0.1


def episode_id_for(task: str, seed: int) -> str:
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "__", task)
    return f"{safe}-s{seed:04d}-{uuid.uuid4().hex[:6]}"


class RecordingSession:
    def __init__(
        self,
        session: zenoh.Session,
        recorder: RecorderNode,
        operator: Operator,
        config: SessionConfig,
        *,
        on_step: Callable[[EpisodeResult, RecorderNode], None] | None = None,
        stop: StopRequest | None = None,
    ) -> None:
        self.config = config
        self._stop = stop
        self.recorder = recorder
        self.operator = operator
        self._session = session
        self._on_step = on_step
        self._publishers = Publishers(session)
        self.saved: list[Path] = []  # ring-buffer episodes written on the operator's "save"
        self._phases: list[tuple[int, tuple[int, str]]] = []  # (stamp, phase) where the operator's phase changed
        self._last_stamp = 0  # the episode's last observation
        self._latest: dict[str, Received] = {}
        self._fresh = threading.Condition()
        prefix = config.robot
        self._robot_stopped = ""  # why the robot's loop died, once its log says so
        self._subscribers = [
            *(
                Subscriber(session, f"{prefix}/{stream}", self._on_observation, queue_size=64)
                for stream in ("sim_state", "task_status")
            ),
            Subscriber(session, f"{prefix}/log", self._on_log, queue_size=64),
        ]
        self.answers = getattr(operator, "answers", True)
        self._token = (
            session.liveliness().declare_token(commander_key(prefix, uuid.uuid4().hex)) if self.answers else None
        )
        self._attached = not self.answers
        self._perturber: Perturber | None = None

    def _on_observation(self, received: Received) -> None:
        with self._fresh:
            self._latest[received.topic.rsplit("/", 1)[-1]] = received
            self._fresh.notify_all()

    def _on_log(self, received: Received) -> None:
        if received.message.name == ROBOT_STOPPED:  # type: ignore[union-attr]
            with self._fresh:
                self._robot_stopped = received.message.message  # type: ignore[union-attr]
                self._fresh.notify_all()

    def _next_observation(self, reset_stamp: int, answered: tuple | None, step: int) -> Observation | None:
        """The first sim_state from the reset on, then each one not answered yet (None: a stop was requested).

        "Not answered" is told by the publisher and its sequence number, not by the stamp: a robot
        node that restarts starts a clock of its own, which may read earlier than the old one's.
        """
        silence = AwakeTimer(self.config.observation_timeout, STOP_POLL)
        with self._fresh:
            while True:
                if self._robot_stopped:
                    raise RobotStopped(self._robot_stopped)
                sim = self._latest.get("sim_state")
                if sim is not None and sim.stamp_ns is not None:
                    fresh = (sim.publisher, sim.seq) != answered if answered else sim.stamp_ns >= reset_stamp
                    if fresh:
                        status = self._status_for(sim.stamp_ns)
                        observation = Observation(sim.stamp_ns, sim.message, status, step)
                        observation.key = (sim.publisher, sim.seq)
                        return observation
                if self.stopped:
                    return None
                left = silence.remaining()
                if left <= 0:
                    break
                self._fresh.wait(min(left, STOP_POLL))
        raise self._silent()

    def _silent(self) -> TransportError:
        """What a robot that stopped publishing says of itself: its loop's reason, or nothing (it is gone)."""
        key = f"{self.config.robot}/service/info"
        try:
            call(self._session, key, b"{}", timeout=STOPPED_ASK_TIMEOUT)
        except TransportError as exc:
            if "the robot node stopped" in str(exc):
                return RobotStopped(str(exc).removeprefix(f"{key}: RuntimeError: "))
        return TransportError(
            f"no observation from {self.config.robot} for {self.config.observation_timeout:.0f} s; "
            "is the robot node running (reel robot) and connected (reel router)?"
        )

    def _status_for(self, stamp: int):
        """The task status published with the observation at ``stamp``, if the robot publishes one.

        The two topics are decoded on threads of their own, so the status (published first) may
        still be on its way when the state is here: a robot that has published statuses before
        is given a moment for this one. Called with ``self._fresh`` held.
        """
        deadline = time.monotonic() + STATUS_GRACE
        while True:
            status = self._latest.get("task_status")
            if status is None or (status.stamp_ns or 0) >= stamp:
                break
            left = deadline - time.monotonic()
            if left <= 0:
                break
            self._fresh.wait(left)
        return status.message if status is not None and status.stamp_ns == stamp else None

    def _call(self, service: str, payload: dict | None = None) -> dict:
        key = f"{self.config.robot}/service/{service}"
        return json.loads(call(self._session, key, json.dumps(payload or {}).encode(), timeout=SERVICE_TIMEOUT))

    @property
    def stopped(self) -> bool:
        """Whether a stop was requested (the episode being recorded ends, and no other begins)."""
        return self._stop is not None and self._stop.is_set()

    def run(self) -> list[EpisodeResult]:
        results = []
        for i in range(self.config.episodes):
            if self.stopped:
                break
            results.append(self.record_episode(self.config.seed + i))
        return results

    def _attach(self) -> dict:
        """The robot's description, once it counts this session among its commanders (a robot that does not
        count them is driven as it is)."""
        deadline = time.monotonic() + ATTACH_TIMEOUT
        info = self._call("info")
        while not self._attached and info.get("commanders", 1) < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
            info = self._call("info")
        self._attached = True
        return info

    def record_episode(
        self, seed: int, *, restore: Message | None = None, metadata: dict | None = None
    ) -> EpisodeResult:
        """One episode from the robot's reset with ``seed`` (or, with ``restore``, from that exact ``SimState``);
        ``metadata`` overrides fields of the episode's metadata (an evaluation's ids, a branch's parent)."""
        info = self._attach()
        meta = EpisodeMetadata(
            episode_id=episode_id_for(info["task"], seed),
            task_id=info["task"],
            language_instruction=info["language"],
            robot=self.config.robot,
            source=self.operator.source,
            operator=self.config.operator_name or self.operator.name,
            seed=seed,
        )
        if self.config.perturbation.active:
            meta = dataclasses.replace(meta, extra={**meta.extra, "perturbation": self.config.perturbation.describe()})
        if info.get("segmentation_ids"):  # which part each id of the cameras' segmentation is, as a sim video says
            ids = ",".join(f"{name}={i}" for name, i in info["segmentation_ids"].items())
            meta = dataclasses.replace(meta, extra={**meta.extra, "segmentation_ids": ids})
        if metadata:
            meta = dataclasses.replace(meta, **metadata)
        # The task rebuilds the exact model (PandaEnv(load_task_file("task.yaml"))); the XML is MuJoCo's own
        # description of it, readable anywhere, though its printed numbers round (about 1e-5 m after a second).
        attachments = {
            "task.yaml": (info["task_yaml"].encode(), "application/yaml"),
            "model.xml": (info["model_xml"].encode(), "application/xml"),
        }
        self.operator.begin(seed, info)
        self._perturber = Perturber(self.config.perturbation, seed) if self.config.perturbation.active else None
        request: dict = {"seed": seed}
        if not self.answers:  # a witness's robot stops at the episode's bound, so the episode ends exactly there
            request |= {"max_steps": self.config.max_steps, "stop_on_success": True}
        if restore is None:
            reset = self._call("reset", request)
        else:
            reset = self._call("restore", request | {"state": base64.b64encode(restore.SerializeToString()).decode()})
        self._robot_stopped = ""  # the robot that answered is running (a restarted one, maybe)
        started = time.monotonic()
        self.recorder.start(meta, attachments, since=(self.config.robot, reset["stamp_ns"]))
        result = EpisodeResult(meta.episode_id, seed, "failure", 0, 0.0, None)
        try:
            event = self._drive(result, reset["stamp_ns"])
        except RobotStopped as exc:
            path, counts = self.recorder.finish("unknown", reason=str(exc))
            result.outcome, result.reason, result.path, result.counts = "unknown", str(exc), str(path), counts
            raise
        except BaseException:
            path, counts = self.recorder.finish("failure", reason="the recording was interrupted")
            result.path, result.counts = str(path), counts
            raise
        result.seconds = time.monotonic() - started
        if event == "discard":
            result.outcome, result.counts = "discarded", self.recorder.discard()
            return result
        result.outcome = {"success": "success", "stopped": "unknown"}.get(event, "failure")
        path, counts = self.recorder.finish(result.outcome, reason=result.reason)
        result.path, result.counts = str(path), counts
        if self._phases:
            skills.write_segments(skills.sidecar_path(path, skills.EXPERT), meta.episode_id, self._segments())
        return result

    def _segments(self) -> list[skills.Segment]:
        """The operator's phases as segments: each from the observation it began at to the next one's (the last to
        the episode's last observation)."""
        ends = [stamp for stamp, _ in self._phases[1:]] + [self._last_stamp]
        return [skills.Segment(start, end, index, label)
                for (start, (index, label)), end in zip(self._phases, ends, strict=True)]  # fmt: skip

    def _drive(self, result: EpisodeResult, reset_stamp: int) -> str:
        """Observation, decision, command, until the operator ends the episode; returns the ending event."""
        answered, step, status = None, 0, None
        self._phases = []
        while step < self.config.max_steps:
            observation = None if self.stopped else self._next_observation(reset_stamp, answered, step)
            if observation is None:
                result.reason = self._stop.reason  # type: ignore[union-attr]
                return "stopped"
            answered, stamp = observation.key, observation.stamp
            status = observation.task_status or status
            decision = self.operator.act(observation)
            self._last_stamp = stamp
            if decision.skill is not None and (not self._phases or self._phases[-1][1] != decision.skill):
                self._phases.append((stamp, decision.skill))
            if decision.teleop is not None:
                codec.set_ns(decision.teleop.timestamp, time.time_ns())  # type: ignore[attr-defined]
                self._publishers.put("teleop/command", decision.teleop)
            if self.answers:
                self._send(decision.command, stamp)
                step += 1
            else:  # a witness may see fewer observations than the robot steps: count the robot's
                step = int(observation.sim_state.step)  # type: ignore[attr-defined]
            result.steps = step
            if self._on_step is not None:
                self._on_step(result, self.recorder)
            if decision.event == "save":
                self._save_ring(result)
            if decision.event in ("success", "failure", "discard"):
                result.reason = decision.reason
                return decision.event
        result.reason = f"ran out of steps ({self.config.max_steps})" + _unmet(status)
        return "failure"

    def _save_ring(self, result: EpisodeResult) -> None:
        meta = EpisodeMetadata(
            episode_id=f"{result.episode_id}-ring-{result.steps}",
            task_id=self.config.task,
            robot=self.config.robot,
            source=self.operator.source,
            seed=result.seed,
        )
        self.saved.append(self.recorder.save_ring(meta))

    def _send(self, command: Command | None, obs_stamp: int) -> None:
        """The answer to the observation at ``obs_stamp``: the operator's command, or a hold. Perturbed, the
        robot gets the noisy command and ``teleop/action`` keeps the operator's (the label, perturbation.py)."""
        source, stamp = self.operator.source, time.time_ns()
        if command is None:
            msg = hold(stamp=stamp, obs_stamp=obs_stamp, source=source)
        elif self._perturber is not None:
            self._publishers.put(LABEL_TOPIC, command.to_action(stamp=stamp, obs_stamp=obs_stamp, source=source))
            msg = self._perturber.apply(command).to_action(stamp=stamp, obs_stamp=obs_stamp, source=source)
        else:
            msg = command.to_action(stamp=stamp, obs_stamp=obs_stamp, source=source)
        self._publishers.put(f"{self.config.robot}/command", msg)

    def close(self) -> None:
        if self._token is not None:
            self._token.undeclare()
        for sub in self._subscribers:
            sub.close()
        self._publishers.close()


def _unmet(status: Message | None) -> str:
    """What of the goal did not hold at the last task status (how far a failed rollout got), as a reason's tail."""
    unmet = [p.predicate for p in status.predicates if not p.value] if status is not None else []  # type: ignore[attr-defined]
    return f" with {', '.join(unmet)} unmet" if unmet else ""
