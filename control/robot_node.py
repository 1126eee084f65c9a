"""The simulated Panda as a Zenoh node: the same topics a real robot driver publishes (ARCHITECTURE.md, nodes).

The node runs a ``RobotLoop`` (the stepping core every simulated robot goes through) and
hands its messages to Zenoh. Each control period (20 Hz) it applies the command received
on ``<robot>/command`` (an ``Action`` whose ``obs_stamp`` names the observation it answers)
and republishes it on ``<robot>/action``. Services (Zenoh queryables) reset the task with a
seed, restore an exact state (to branch from a recorded one), return the exact state, and
describe the node (task, model XML) so a recorder can attach what is needed to re-simulate.
A reset or restore may bound its episode (``max_steps``, ``stop_on_success``): the node then
stops stepping at the bound and waits for the next reset, so an evaluation's rollouts end
exactly where their budget or their success says, however fast the policy answers.

**Lock-step.** A commander (a recording session's operator, a policy node, an evaluation)
announces itself with a Zenoh liveliness token on ``<robot>/commander/<id>``. While one is
alive, the node steps only once the command answering its latest observation has arrived
(a ``hold`` answer steps on with the last targets). If none arrives within
``command_timeout`` it steps holding the last targets, counts a missed step, and says so on
``<robot>/log``, which a recording keeps. Without a commander it free-runs, applying the
newest command whenever it comes, as a real robot's driver would. ``speed`` paces the
simulation against the wall clock (1: real time); 0 runs as fast as the slowest participant.

**Every command is counted.** Each sample on ``<robot>/command`` ends in exactly one of
``COMMAND_OUTCOMES``: applied, clamped, unstamped (applied, but it came without roboreel's
attachment: a plain Zenoh client), hold, superseded (a newer command, or a reset, replaced it
before the robot stepped), or rejected with its cause. What the transport cannot decode and
what the safety filter rejects outright is counted as it arrives, so it never displaces a
good command; a failed IK solve is counted when the robot steps. Only what the robot took is
republished on ``<robot>/action``. After each step with anything but applied commands and
holds, a ``command/counts`` line on ``<robot>/log`` says what (an episode's counts are those
lines plus its actions). If the loop dies anyway, a ``robot/stopped`` line says why, and the
services answer with that reason.
"""

from __future__ import annotations

import base64
import collections
import json
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import zenoh

from ..schemas import builders
from ..schemas.codec import to_ns
from ..schemas.command import COMMAND_COUNTS, MISSED_STEP, ROBOT_STOPPED, Command, CommandError, commander_key, is_hold
from ..schemas.messages import MESSAGE_TYPES
from ..schemas.transport import (
    UNDECODABLE,
    WRONG_ENCODING,
    WRONG_TYPE,
    AwakeTimer,
    Publishers,
    Received,
    SchemaService,
    Service,
    Subscriber,
    Undelivered,
)
from . import state_messages as msgs
from .env import EnvConfig, PandaEnv
from .loop import RobotLoop
from .safety import APPLIED, CLAMPED, NON_FINITE, OUT_OF_RANGE, SOLVER_FAILURE, CommandRejected
from .tasks.loader import dump_yaml
from .tasks.registry import get_task
from .tasks.spec import TaskSpec
from .tasks.variants import apply_variant

SimState = MESSAGE_TYPES["roboreel.SimState"]
Log = MESSAGE_TYPES["foxglove.Log"]
#: Seconds a service request waits for the loop (which answers between control steps, after its first reset).
ANSWER_TIMEOUT = 120.0
#: Seconds between looks at the clock while lock-step waits for a command (a late answer wakes it at once).
ANSWER_LOOK = 0.1
UNSTAMPED, HOLD, SUPERSEDED, MALFORMED = "unstamped", "hold", "superseded", "malformed"
#: Why a command was rejected: the transport's causes, then the command's own (unknown space, wrong length), then
#: the safety filter's.
REJECTIONS = (UNDECODABLE, WRONG_TYPE, WRONG_ENCODING, MALFORMED, NON_FINITE, OUT_OF_RANGE, SOLVER_FAILURE)
#: What became of a sample on ``<robot>/command``: each is counted in exactly one (see the module docstring).
COMMAND_OUTCOMES = (APPLIED, CLAMPED, UNSTAMPED, HOLD, SUPERSEDED, *REJECTIONS)
#: Outcomes that need no log line: what a commander's commands do when all is well.
_ROUTINE = frozenset((APPLIED, HOLD))


def clock_before(stamp: int, state_hz: float = 100.0) -> int:
    """Where a new node's clock starts for its restore to be stamped ``stamp``: its first reset and the restore each
    advance the clock by one state period (a branch continues its parent's timeline)."""
    return stamp - 2 * round(1e9 / state_hz)


@dataclass(frozen=True)
class RobotNodeConfig:
    task: str
    robot: str = "panda"
    cameras: tuple[str, ...] = ()
    image_size: int = 128
    jpeg: bool = True
    state_hz: float = 100.0
    speed: float = 1.0  # simulated seconds per wall-clock second; 0: as fast as the slowest participant
    seed: int = 0
    command_timeout: float = 1.0  # lock-step: seconds to wait for the answer to an observation
    variant: str | None = None  # a generalisation variant (control.tasks.variants), drawn anew at each reset
    clock_ns: int | None = None  # where the simulated clock starts (default: the wall clock at start)
    wait_for_reset: bool = False  # after the first reset, step only once a reset (or restore) asks: rollouts' robot
    segmentation: bool = False  # publish each camera's per-pixel part ids; ``info`` names them (segmentation_ids)


@dataclass
class RobotNodeStats:
    control_steps: int = 0
    #: How many samples on <robot>/command ended in each of COMMAND_OUTCOMES: every key there from the start, so
    #: other threads may read while the node counts (a dict that grew meanwhile would fail their iteration).
    commands: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COMMAND_OUTCOMES, 0))
    arrived: int = 0  # samples on <robot>/command that reached the node: ``counted`` once each has its outcome
    missed_steps: int = 0  # lock-step: no answer within the timeout, stepped holding the last targets
    late_steps: int = 0  # control periods the machine could not keep up with real time
    last_rejection: str = ""  # why the latest rejected command was rejected
    last_error: str = ""  # why the control loop stopped, if it did
    resets: int = 0

    @property
    def rejected(self) -> int:
        return sum(self.commands[cause] for cause in REJECTIONS)

    @property
    def counted(self) -> int:
        return sum(self.commands.values())


@dataclass(frozen=True, slots=True)
class _Pending:
    """A command that passed the checks made on arrival, waiting for the robot's next step."""

    command: Command | None  # None: a hold
    obs_stamp: int  # the observation it answers: its own, or (a plain client's) the latest when it arrived
    answers: int  # the obs_stamp it carries itself (0 without): lock-step steps only on an answer
    unstamped: bool  # no roboreel attachment (a plain Zenoh client)
    source: str


@dataclass
class _Request:
    kind: str
    payload: bytes
    done: threading.Event = field(default_factory=threading.Event)
    reply: bytes = b""
    error: str = ""


class RobotNode:
    """Runs one ``PandaEnv`` behind Zenoh topics; ``run`` blocks until ``stop`` is set."""

    def __init__(self, session: zenoh.Session, config: RobotNodeConfig, task: TaskSpec | None = None) -> None:
        """``task`` (e.g. one read from an episode's attachment) stands in for ``config.task``'s name."""
        self.config = config
        self.prefix = config.robot
        self._task = task if task is not None else get_task(config.task)
        self._env_config = EnvConfig(cameras=(), image_size=config.image_size)
        self._publishers = Publishers(session)
        self._sim_topic = f"{config.robot}/sim_state"
        self._observed_ns = 0  # when the latest observation was published (perf counter)
        #: the wait for the command answering it (while this process runs: a stopped one's gap is not the commander's)
        self._answer_wait = AwakeTimer(self.config.command_timeout, ANSWER_LOOK)
        self.loop = RobotLoop(
            PandaEnv(self._task, self._env_config),
            self._emit,
            robot=config.robot,
            cameras=config.cameras,
            jpeg=config.jpeg,
            state_hz=config.state_hz,
            clock_ns=config.clock_ns,
            segmentation=config.segmentation,
        )
        self._bound: tuple[int | None, bool] = (None, False)  # (max_steps, stop_on_success) of this episode
        self.halted = False  # the episode reached its bound: no stepping until the next reset
        self.stats = RobotNodeStats()
        self.failure: BaseException | None = None  # what stopped the loop, if it stopped on an error
        self._serving = True  # until ``run`` returns: requests queued after it would wait for nobody
        self._pending: _Pending | None = None
        self._unlogged: collections.Counter[str] = collections.Counter()  # outcomes no log line has told yet
        self.answer_latency_ns: collections.deque[int] = collections.deque(maxlen=100_000)
        self._commanders: set[str] = set()
        self._wake = threading.Condition()  # a command, a commander or a service request arrived
        self._requests: queue.Queue[_Request] = queue.Queue()
        self._subscriber = Subscriber(
            session, f"{self.prefix}/command", self._on_command, queue_size=64, on_undelivered=self._on_undelivered
        )
        self._liveliness = session.liveliness().declare_subscriber(
            commander_key(self.prefix), self._on_commander, history=True
        )
        self._services = [
            Service(session, f"{self.prefix}/service/{name}", self._service(name))
            for name in ("reset", "restore", "state", "info")
        ]
        self._schemas = SchemaService(session)  # so clients without our code can decode what the node publishes

    @property
    def env(self) -> PandaEnv:
        return self.loop.env

    @property
    def lockstep(self) -> bool:
        return bool(self._commanders)

    def _emit(self, topic: str, message) -> None:
        if topic == self._sim_topic:  # the observation is complete: its answer's latency and wait count from here
            self._observed_ns = time.perf_counter_ns()
            self._answer_wait = AwakeTimer(self.config.command_timeout, ANSWER_LOOK)
        self._publishers.put(topic, message)

    # --- inputs ----------------------------------------------------------------------------
    def _on_command(self, received: Received) -> None:
        """Check a command as it arrives (what no robot state can fix is rejected here, so it never displaces a
        good one) and make it the one the next step applies."""
        self.stats.arrived += 1  # only this subscriber's thread counts arrivals
        message: Any = received.message
        try:
            command = None
            if not is_hold(message):
                command = Command.from_action(message)
                self.env.controller.safety.check(command.space, list(message.values), command.gripper)
        except CommandError as exc:
            return self._count(MALFORMED, f"{received.topic}: {exc}")
        except CommandRejected as exc:
            return self._count(exc.cause, f"{received.topic}: {exc}")
        answers = to_ns(message.obs_stamp)
        if not 0 <= answers < 2**63:  # the robot stamps its action with it: it must be a time
            return self._count(MALFORMED, f"{received.topic}: obs_stamp {answers} ns is not a time")
        with self._wake:
            unstamped = received.publisher is None
            pending = _Pending(command, answers or self.loop.obs_stamp, answers, unstamped, message.source or "teleop")
            lockstep, latest = bool(self._commanders), self.loop.obs_stamp
            if lockstep and answers == latest:
                self.answer_latency_ns.append(time.perf_counter_ns() - self._observed_ns)
            if self._pending is not None:
                if lockstep and self._pending.answers == latest and answers != latest:
                    return self._count(SUPERSEDED)  # a stray command does not displace the awaited answer
                self._count(SUPERSEDED)
            self._pending = pending
            self._wake.notify_all()

    def _on_undelivered(self, sample: Undelivered) -> None:
        self.stats.arrived += 1
        self._count(sample.cause, sample.why)

    def _count(self, outcome: str, why: str = "") -> None:
        """One sample's outcome (and, for a rejection, why); the next step's log line tells it."""
        with self._wake:
            self.stats.commands[outcome] += 1
            if outcome not in _ROUTINE:
                self._unlogged[outcome] += 1
            if why:
                self.stats.last_rejection = why

    def _on_commander(self, sample: zenoh.Sample) -> None:
        with self._wake:
            if sample.kind == zenoh.SampleKind.PUT:
                self._commanders.add(str(sample.key_expr))
            else:
                self._commanders.discard(str(sample.key_expr))
            self._wake.notify_all()

    def _service(self, kind: str) -> Callable[[bytes], bytes]:
        def handle(payload: bytes) -> bytes:
            if self.failure is not None:
                raise RuntimeError(self.stopped)
            request = _Request(kind, payload)
            with self._wake:
                if not self._serving:
                    raise RuntimeError("the robot node stopped: it was asked to stop")
                self._requests.put(request)
                self._wake.notify_all()
            if not request.done.wait(timeout=ANSWER_TIMEOUT):
                raise TimeoutError(f"the robot node did not answer {kind} within {ANSWER_TIMEOUT:.0f} s")
            if request.error:
                raise RuntimeError(request.error)
            return request.reply

        return handle

    def _answer(self, request: _Request) -> None:
        try:
            if request.kind in ("reset", "restore"):
                payload = json.loads(request.payload or b"{}")
                self._bound = (payload.get("max_steps"), bool(payload.get("stop_on_success", False)))
                if request.kind == "reset":
                    self._reset(int(payload.get("seed", 0)))
                else:
                    self._restore(SimState.FromString(base64.b64decode(payload["state"])))
                reply = {"stamp_ns": self.loop.obs_stamp, "init": self.env.init_values(), "task": self.env.task.name}
                request.reply = json.dumps(reply).encode()
            elif request.kind == "state":
                request.reply = msgs.sim_state(self.env, self.loop.obs_stamp, self.loop.step_index).SerializeToString()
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
            "segmentation_ids": dict(self.env.scene.part_ids) if self.config.segmentation else {},
            "model_xml": self.env.scene.xml,
            "task_yaml": dump_yaml(task),
            "stamp_ns": self.loop.obs_stamp,
            "commanders": len(self._commanders),
            "command_timeout": self.config.command_timeout,
            "control_steps": self.stats.control_steps,
            "missed_steps": self.stats.missed_steps,
            "commands": dict(self.stats.commands),
            "answer_latency_ms": self.answer_latency_ms(),
            "variant": self.config.variant or "",
        }

    def answer_latency_ms(self) -> dict[str, float]:
        """Percentiles of the lock-step round trip: from publishing an observation to receiving its answer."""
        with self._wake:  # the subscriber's thread appends
            latencies = np.array(self.answer_latency_ns, dtype=np.float64) / 1e6
        if not len(latencies):
            return {"count": 0}
        p50, p99 = np.percentile(latencies, [50, 99])
        return {"count": len(latencies), "p50": float(p50), "p99": float(p99), "max": float(latencies.max())}

    # --- the loop --------------------------------------------------------------------------
    def _reset(self, seed: int) -> None:
        if self.config.variant:  # the variant's scene is drawn from the reset's seed
            task, env_config = apply_variant(self._task, self._env_config, self.config.variant, seed=seed)
            self.env.close()
            self.loop.env = PandaEnv(task, env_config)
        self._forget_command()
        self.halted = False
        self.loop.reset(seed)
        self.stats.resets += 1

    def _restore(self, state) -> None:
        self._forget_command()
        self.halted = False
        self.loop.restore(msgs.env_state_from(state))

    @property
    def stopped(self) -> str:
        """Why the control loop stopped, as the services and the log say it ("" while it runs)."""
        return f"the robot node stopped: {self.stats.last_error}" if self.failure is not None else ""

    def _forget_command(self) -> None:
        with self._wake:
            if self._pending is not None:  # a command for the previous episode must not move the new one
                self._pending = None
                self._count(SUPERSEDED)

    def run(self, stop: threading.Event) -> None:
        """Reset with the configured seed, then step (paced by ``speed``, in lock-step while a commander is
        attached) until ``stop`` is set, answering services between steps. Everything that renders runs here:
        a GL context belongs to the thread that made it."""
        try:
            self._reset(self.config.seed)
            self.halted = self.config.wait_for_reset
            self._loop(stop)
        except BaseException as exc:
            self.stats.last_error = f"{type(exc).__name__}: {exc}"
            self.failure = exc
            self._log_counts()
            log = Log(level=Log.ERROR, message=self.stopped, name=ROBOT_STOPPED)  # a recorder closes its episode
            self._publishers.put(f"{self.prefix}/log", builders.stamped(log, self.loop.obs_stamp))
            raise
        finally:
            # Stopped or dead, nothing serves requests any more: callers waiting on one (a reset at an episode's
            # boundary) hear why now instead of timing out, and so do those who ask later.
            with self._wake:
                self._serving = False
            while not self._requests.empty():
                request = self._requests.get()
                request.error = self.stopped or "the robot node stopped: it was asked to stop"
                request.done.set()
            self.env.close()  # the renderer, from the thread that made its context

    def _loop(self, stop: threading.Event) -> None:
        wall0, sim0 = time.monotonic_ns(), self.loop.clock_ns
        while not stop.is_set():
            if not self._requests.empty():
                while not self._requests.empty():
                    self._answer(self._requests.get())
                wall0, sim0 = time.monotonic_ns(), self.loop.clock_ns  # a reset takes time: do not rush to catch up
            if self.halted:
                with self._wake:
                    if self._requests.empty() and not stop.is_set():
                        self._wake.wait(0.1)
                continue
            ready, received = self._next_command(stop)
            if not ready:
                continue  # a service request (or stop) came first: serve it, then wait for the new observation
            self._step(received)
            if self.config.speed > 0:
                due = wall0 + (self.loop.clock_ns - sim0) / self.config.speed
                wait = due - time.monotonic_ns()
                if wait > 0:
                    stop.wait(wait / 1e9)
                elif -wait > self.loop.period_ns:
                    self.stats.late_steps += 1

    def _next_command(self, stop: threading.Event) -> tuple[bool, _Pending | None]:
        """(ready to step, the command to apply). Free-running: the newest command not applied yet, if any. In
        lock-step: the command answering the latest observation, waited for up to the timeout (None then: a
        missed step); not ready when a service request or ``stop`` interrupts the wait. The timeout runs from when
        the observation was published, not from this call: a caller polling a service between the robot's steps
        would otherwise restart it with every request, and a robot whose commander never answers would wait forever
        instead of missing a step. It counts only while this process runs (``AwakeTimer``): a node stopped and
        continued would otherwise miss the step its commander, stopped with it or not, was answering."""
        wait = self._answer_wait
        with self._wake:
            while True:
                pending = self._pending
                if pending is not None and (not self._commanders or pending.answers == self.loop.obs_stamp):
                    self._pending = None
                    return True, pending
                if not self._commanders:
                    return True, None
                if not self._requests.empty() or stop.is_set():
                    return False, None
                left = wait.remaining()
                if left <= 0:
                    self._missed()
                    return True, None
                self._wake.wait(min(left, wait.look))

    def _missed(self) -> None:
        self.stats.missed_steps += 1
        text = (f"missed step: no command answered the observation at {self.loop.obs_stamp} within "
                f"{self.config.command_timeout:g} s; stepped holding the last targets")  # fmt: skip
        log = Log(level=Log.WARNING, message=text, name=MISSED_STEP)
        self._publishers.put(f"{self.prefix}/log", builders.stamped(log, self.loop.obs_stamp))

    def _step(self, pending: _Pending | None) -> None:
        if pending is None or pending.command is None:
            self.loop.step(None)
            if pending is not None:
                self._count(HOLD)
        else:
            verdict = self.loop.step(pending.command, obs_stamp=pending.obs_stamp, source=pending.source)
            assert verdict is not None
            if not verdict:
                self._count(verdict.outcome, f"{self.prefix}/command: {verdict.why}")
            else:
                self._count(UNSTAMPED if pending.unstamped else verdict.outcome)
        max_steps, stop_on_success = self._bound
        reached = max_steps is not None and self.loop.step_index >= max_steps
        self.halted = reached or (stop_on_success and self.loop.succeeded)
        self.stats.control_steps += 1
        if self._unlogged:
            self._log_counts()

    def _log_counts(self) -> None:
        """The ``command/counts`` line of what the robot did not simply apply since the previous line."""
        with self._wake:
            counts, self._unlogged = dict(self._unlogged), collections.Counter()
        if not counts:
            return
        rejected = any(outcome in REJECTIONS for outcome in counts)
        text = json.dumps({"counts": counts, "why": self.stats.last_rejection if rejected else ""})
        log = Log(level=Log.WARNING if rejected else Log.INFO, message=text, name=COMMAND_COUNTS)
        self._publishers.put(f"{self.prefix}/log", builders.stamped(log, self.loop.obs_stamp))

    def close(self) -> None:
        self._subscriber.close()
        self._forget_command()  # what never got a step is counted too
        self._log_counts()
        self._liveliness.undeclare()
        for service in self._services:
            service.close()
        self._schemas.close()
        self._publishers.close()
        self.env.close()
