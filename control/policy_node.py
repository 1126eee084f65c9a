"""A policy as a Zenoh node: it reads the robot's topics and answers every observation with a command.

One subscription on ``<robot>/**`` delivers the robot's messages in the order they were
published, so when an observation's ``sim_state`` arrives (the robot publishes it last) the
node holds that observation's every message. It hands them to the policy, then publishes
the command on ``<robot>/command`` (``obs_stamp``: the observation it answers) and what the
policy produced on ``<robot>/policy_output``. A liveliness token makes it the robot's
commander, so a robot node steps in lock-step with it (ARCHITECTURE.md, "the robot loop").
Then a policy that defines ``prepare_next`` does what it can ahead of the next observation,
while the robot steps (``control.policy.Policy``).

The same node serves ``reel policy`` (a process of its own), ``reel eval`` (in the
evaluating process, on its in-process session or through a router to a ``reel robot``) and
``reel debug --branch``. An observation with ``sim_state.step == 0`` begins an episode: the
policy is reset with the task's language instruction, asked of the robot's ``info`` service.
"""

from __future__ import annotations

import json
import threading
import time
import uuid
from dataclasses import dataclass

import zenoh
from google.protobuf.message import Message

from ..schemas import builders, codec
from ..schemas.command import commander_key
from ..schemas.messages import MESSAGE_TYPES
from ..schemas.transport import Publishers, Received, Subscriber, call
from .policy import Policy

PolicyOutput = MESSAGE_TYPES["roboreel.PolicyOutput"]
#: What the robot receives rather than publishes, or what only says how it went: never part of an observation.
NOT_OBSERVED = ("command", "action", "policy_output", "log")
#: Seconds the robot's ``info`` service may take to answer (a robot just started is still building its scene).
INFO_TIMEOUT = 60.0


@dataclass
class PolicyNodeStats:
    answered: int = 0  # observations answered with a command
    episodes: int = 0  # episode starts seen (the policy reset)
    failures: int = 0  # observations the policy could not answer (``last_error`` says why)
    last_error: str = ""
    act_ns: int = 0  # time spent in the policy (acting and preparing), in total


class PolicyNode:
    def __init__(self, session: zenoh.Session, policy: Policy, *, robot: str = "panda", source: str = "policy") -> None:
        self.policy = policy
        self.robot = robot
        self.source = source
        self.stats = PolicyNodeStats()
        self._prepare = getattr(policy, "prepare_next", None)
        self._session = session
        self._prefix = f"{robot}/"
        self._latest: dict[str, Message] = {}
        self._joined = True  # until the first observation: it may close a period the subscription joined midway
        self._language: dict[str, str] = {}  # task id -> language instruction
        self._lock = threading.Lock()
        self._publishers = Publishers(session)
        self._subscriber = Subscriber(session, f"{robot}/**", self._on_sample, queue_size=4096)
        self._token = session.liveliness().declare_token(commander_key(robot, uuid.uuid4().hex))

    def _on_sample(self, received: Received) -> None:
        stream = received.topic[len(self._prefix) :]
        if stream in NOT_OBSERVED or received.message is None:
            return
        with self._lock:
            self._latest[stream] = received.message
            if stream == "sim_state":
                self._answer(received)
                self._joined = False

    def _answer(self, received: Received) -> None:
        state = received.message
        obs_stamp = received.stamp_ns if received.stamp_ns is not None else codec.message_time_ns(state)
        try:
            if state.step == 0:  # type: ignore[attr-defined]
                self.policy.reset(self._language_of(self._latest.get("task_status")))
                self.stats.episodes += 1
            began = time.perf_counter_ns()
            decision = self.policy.act(self._latest)
            self.stats.act_ns += time.perf_counter_ns() - began
        except Exception as exc:  # the robot misses this step (and says so); the node goes on with the next
            self.stats.last_error = f"{type(exc).__name__}: {exc}"
            self.stats.failures += not self._joined  # joined midway, the first may lack what came before it
            return
        # On the robot's clock, at the observation answered: a simulated robot's clock runs ahead of the wall's.
        action = decision.command.to_action(stamp=obs_stamp, obs_stamp=obs_stamp, source=self.source)
        self._publishers.put(f"{self.robot}/command", action)
        output = PolicyOutput(skill_index=decision.skill_index)
        output.action.CopyFrom(action)
        output.obs_stamp.CopyFrom(action.obs_stamp)
        if decision.subgoal is not None:
            output.subgoal.CopyFrom(codec.tensor(decision.subgoal))
        self._publishers.put(f"{self.robot}/policy_output", builders.stamped(output, obs_stamp))
        self.stats.answered += 1
        if self._prepare is not None:
            self._prepare_next()

    def _prepare_next(self) -> None:
        began = time.perf_counter_ns()
        try:
            self._prepare()
        except Exception as exc:  # the next act does the work itself; the summary shows why it had to
            self.stats.last_error = f"prepare_next: {type(exc).__name__}: {exc}"
        self.stats.act_ns += time.perf_counter_ns() - began

    def _language_of(self, status: Message | None) -> str:
        """The language instruction of the robot's task (asked once per task)."""
        task = status.task_id if status is not None else ""  # type: ignore[attr-defined]
        if task not in self._language:
            info = json.loads(call(self._session, f"{self.robot}/service/info", b"{}", timeout=INFO_TIMEOUT))
            self._language[task] = info.get("language", "")
        return self._language[task]

    def close(self) -> None:
        self._token.undeclare()
        self._subscriber.close()
        self._publishers.close()
