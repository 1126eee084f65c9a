"""What a recording session and its operator exchange each control step.

The operator may be a person behind a device (``recorder.devices``), the task's scripted
expert (``control.experts.operator``) or an earlier episode; those live in packages that
may not import each other (ARCHITECTURE.md section 1), so the interface they share lives here,
next to the messages it carries.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from google.protobuf.message import Message

from .command import Command

#: Events an operator can raise: the first three end the episode, "save" writes the ring buffer.
EVENTS = ("success", "failure", "discard", "save")


@dataclass
class Observation:
    """The newest state of the robot, as its node published it."""

    stamp: int  # the sim_state's timestamp: a command answering it carries it as obs_stamp
    sim_state: Message
    task_status: Message | None  # None when it has not arrived with this sim_state
    step: int  # observations answered so far this episode
    key: tuple = ()  # (publisher, sequence number) of the sim_state: which sample this is


@dataclass
class Decision:
    """What the operator does at one observation."""

    command: Command | None = None  # None: hold the last targets
    teleop: Message | None = None  # the raw device input, recorded on teleop/command
    event: str | None = None  # one of EVENTS
    reason: str = ""  # why, for a failure
    #: the phase the operator acts in (index, label), where it acts in phases: the scripted expert's plan step.
    #: The session writes the phases beside the episode (``schemas.skills``), the ground truth of segmentation.
    skill: tuple[int, str] | None = None


class Operator(Protocol):
    name: str
    source: str  # the episode's source: teleop | scripted | replay

    def begin(self, seed: int, info: dict) -> None:
        """A new episode starts from the robot's reset with ``seed``; ``info`` is the robot's description."""

    def act(self, observation: Observation) -> Decision:
        """Answer one observation; called once per control step."""
