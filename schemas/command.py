"""The one command type: what an operator or a policy asks of the robot, and its one form on the wire.

``Command`` is what the controller takes (an action in a named space plus a gripper); on
Zenoh and in episodes it travels as ``roboreel.Action`` (ARCHITECTURE.md section 5), and
``to_action`` / ``from_action`` are the only two conversions. A commander in lock-step
(ARCHITECTURE.md, "the robot loop") answers every observation, also when it has nothing
to change: ``hold`` is that answer, an ``Action`` in the space ``hold`` that lets the robot
step on with its last targets.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import codec
from .errors import RoboreelError
from .messages import MESSAGE_TYPES

Action = MESSAGE_TYPES["roboreel.Action"]

#: Action spaces and how many values each takes (the gripper apart).
SPACES = {"ee_delta": 6, "ee_pose": 7, "joint_position": 7}
#: The space of an answer that changes nothing (see the module docstring).
HOLD = "hold"
#: Where a perturbed recording (recorder/perturbation.py) keeps the operator's own commands, beside the noisy ones
#: the robot applied on ``<robot>/action``: the labels a learner takes.
LABEL_TOPIC = "teleop/action"
#: The ``name`` of the ``<robot>/log`` lines a robot writes for each lock-step it missed (no answer in time).
MISSED_STEP = "lockstep/missed"
#: The ``name`` of the ``<robot>/log`` lines that count, since the previous one, the samples on ``<robot>/command``
#: the robot did not simply apply (clamped, unstamped, superseded, rejected by cause): a JSON object
#: ``{"counts": {outcome: n}, "why": "..."}`` (control/robot_node.py).
COMMAND_COUNTS = "command/counts"
#: The ``name`` of the ``<robot>/log`` line a robot writes when its control loop dies: the message is the reason.
ROBOT_STOPPED = "robot/stopped"


class CommandError(RoboreelError, ValueError):
    """A command in an unknown space or with the wrong number of values; the message says which."""


@dataclass(frozen=True)
class Command:
    """An action as the controller takes it: ``values`` in ``space`` plus a gripper in [-1, 1] (1 closes)."""

    space: str
    values: np.ndarray
    gripper: float

    def __post_init__(self) -> None:
        expected = SPACES.get(self.space)
        if expected is None:
            raise CommandError(f"unknown action space {self.space!r}; known: {', '.join(SPACES)}")
        if np.shape(self.values) != (expected,):
            raise CommandError(f"{self.space} takes {expected} values, got shape {np.shape(self.values)}")

    def to_action(self, *, stamp: int, obs_stamp: int, source: str) -> Any:
        """The ``roboreel.Action`` answering the observation stamped ``obs_stamp`` (both int ns)."""
        msg = Action(space=self.space, values=[float(v) for v in self.values], gripper=float(self.gripper),
                     source=source)  # fmt: skip
        codec.set_ns(msg.obs_stamp, obs_stamp)
        codec.set_ns(msg.timestamp, stamp)
        return msg

    @classmethod
    def from_action(cls, msg: Any) -> Command:
        """The command an ``Action`` asks for (not a hold: see ``is_hold``); its shape is checked."""
        return cls(msg.space, np.asarray(msg.values, dtype=float), float(msg.gripper))


def commander_key(robot: str, ident: str = "*") -> str:
    """The Zenoh liveliness key a commander of ``robot`` declares while it answers the robot's observations
    (``*``: all of them); the robot steps in lock-step while one is alive."""
    return f"{robot}/commander/{ident}"


def hold(*, stamp: int, obs_stamp: int, source: str) -> Any:
    """The ``Action`` that answers an observation without a new target."""
    msg = Action(space=HOLD, source=source)
    codec.set_ns(msg.obs_stamp, obs_stamp)
    codec.set_ns(msg.timestamp, stamp)
    return msg


def is_hold(msg: Any) -> bool:
    return msg.space == HOLD
