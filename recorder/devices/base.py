"""What every teleop device gives the recorder, and how its input becomes an ``ee_delta`` action.

A device only turns raw input (key bytes, HID reports, a recorded episode) into a
``roboreel.TeleopCommand``: normalized axes, the names of the buttons held, and the
gripper as the device sees it. Scaling into metres and radians lives in
:class:`TeleopMapping`, one place for all devices, so switching from a keyboard to a
SpaceMouse never changes how far the robot moves per step (ARCHITECTURE.md section 5).

Buttons travel as *levels* (held now or not), because a level survives a dropped Zenoh
sample or a missed poll while a one-shot event would not; :class:`ButtonLatch` turns the
levels back into edges on whichever side needs events.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import StrEnum
from types import TracebackType
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from roboreel.schemas.codec import set_ns
from roboreel.schemas.errors import RoboreelError
from roboreel.schemas.messages import MESSAGE_TYPES

#: The protobuf type a device emits on ``teleop/command``.
TeleopCommand = MESSAGE_TYPES["roboreel.TeleopCommand"]

#: TeleopCommand's motion fields, in the order of an ``ee_delta`` action's values.
AXES: tuple[str, ...] = ("vx", "vy", "vz", "wx", "wy", "wz")

#: Teleop runs at 20 Hz (ARCHITECTURE.md section 5); devices size their timing windows against it.
POLL_HZ = 20.0


class Button(StrEnum):
    """Button names shared by all devices, so the recorder reacts the same whichever one is used."""

    GRIPPER = "gripper"  # toggle open / closed
    START = "start"  # begin an episode
    SUCCESS = "success"  # end the episode, outcome success
    FAILURE = "failure"  # end the episode, outcome failure
    DISCARD = "discard"  # drop the episode
    SAVE = "save"  # write out the recorder's ring buffer


class ButtonLatch:
    """Turns button levels into rising edges, so a held button fires once, not once per poll."""

    def __init__(self) -> None:
        self._held: frozenset[str] = frozenset()

    def update(self, pressed: Iterable[str]) -> frozenset[str]:
        """The buttons pressed now that were not pressed at the previous update."""
        now = frozenset(pressed)
        edges = now - self._held
        self._held = now
        return edges


class GripperToggle:
    """Open/closed state flipped by the gripper button's edges: no device has a held-to-close trigger."""

    def __init__(self, closed: bool = False) -> None:
        self.closed = closed
        self._latch = ButtonLatch()

    def update(self, pressed: Iterable[str]) -> float:
        """The gripper command after this poll's buttons: 1.0 closed, -1.0 open."""
        if Button.GRIPPER in self._latch.update(pressed):
            self.closed = not self.closed
        return 1.0 if self.closed else -1.0


def make_command(
    device: str, now_ns: int, axes: Sequence[float], buttons: Iterable[str], gripper: float
) -> TeleopCommand:
    """One TeleopCommand from plain numbers, so devices never touch protobuf field names themselves."""
    cmd = TeleopCommand(device=device, buttons=[str(b) for b in buttons], gripper=float(gripper))
    for name, value in zip(AXES, axes, strict=True):
        setattr(cmd, name, float(value))
    set_ns(cmd.timestamp, now_ns)
    return cmd


@dataclass(frozen=True)
class TeleopMapping:
    """How normalized device deflection becomes an ``ee_delta`` step in the robot base frame.

    Scales are per control step, not per second, because the recorder sends one action per
    20 Hz tick and a step bound is what the safety limits check. The deadband hides the
    sensor noise of a SpaceMouse at rest; the range outside it is stretched back to [0, 1],
    so motion starts smoothly at the deadband's edge and full deflection still reaches the
    full scale.
    """

    translation_scale: float = 0.01  # metres per step at full deflection
    rotation_scale: float = 0.05  # radians per step at full deflection
    deadband: float = 0.05

    def __post_init__(self) -> None:
        if not 0.0 <= self.deadband < 1.0:
            raise ValueError(f"deadband {self.deadband} must be in [0, 1)")

    @property
    def _scales(self) -> np.ndarray:
        return np.array([self.translation_scale] * 3 + [self.rotation_scale] * 3)

    def to_action(self, cmd: TeleopCommand) -> tuple[np.ndarray, float]:
        """(dx, dy, dz, droll, dpitch, dyaw) and the gripper in [-1, 1]; rejects NaN before it can move a robot."""
        raw = np.array([getattr(cmd, name) for name in AXES], dtype=float)
        for name, value in zip((*AXES, "gripper"), (*raw, cmd.gripper), strict=True):
            if not math.isfinite(value):
                raise ValueError(f"teleop device {cmd.device!r} sent {value} on axis {name!r}")
        magnitude = np.clip((np.abs(raw) - self.deadband) / (1.0 - self.deadband), 0.0, 1.0)  # over-deflection: 1
        return np.sign(raw) * magnitude * self._scales, float(np.clip(cmd.gripper, -1.0, 1.0))

    def to_device(self, values: Sequence[float]) -> np.ndarray:
        """The deflection whose :meth:`to_action` gives ``values`` (clipped to full deflection).

        Devices that know the action they want (a replayed episode, a scripted expert) use it
        to publish a TeleopCommand that agrees with the action actually sent.
        """
        ratio = np.asarray(values, dtype=float) / self._scales
        magnitude = np.where(ratio == 0.0, 0.0, self.deadband + np.abs(ratio) * (1.0 - self.deadband))
        return np.sign(ratio) * np.clip(magnitude, 0.0, 1.0)


class ExactAction(NamedTuple):
    """An action to send as is, bypassing :class:`TeleopMapping`."""

    space: str  # ee_delta | ee_pose | joint_position
    values: tuple[float, ...]
    gripper: float


@runtime_checkable
class ActionSource(Protocol):
    """A device that knows the exact action for each step (replay, scripted expert).

    Re-deriving such an action from a TeleopCommand would pass it through the deadband,
    clipping and scaling, so the recorder asks for the action itself instead.
    """

    def next_action(self) -> ExactAction | None:
        """The action for the step the last ``poll`` opened; None when there is none. Does not advance."""
        ...


class DeviceError(RoboreelError, OSError):
    """A device that cannot be opened or named; the message says which and the fix (plug it in, install its
    driver, pick a known one)."""


class Device(ABC):
    """A teleop input polled by the recorder at 20 Hz.

    ``poll`` must never block: the recorder's tick also publishes actions, and a device
    waiting for input would stall the robot. Devices are context managers so a terminal
    or HID handle is released even when the recording loop raises.
    """

    name: str
    #: What ``--device NAME:ARGUMENT`` carries after the colon, e.g. ``EPISODE.mcap``; empty: the device takes none.
    argument: str = ""

    @abstractmethod
    def poll(self, now_ns: int) -> TeleopCommand | None:
        """The command for this tick; None when the device has nothing to say yet, and then no action is sent."""

    def begin_episode(self) -> None:  # noqa: B027 - only a device a person reads from has anything to show
        """Called as each episode starts, before the first poll: where a device shows its operator what to press."""

    def close(self) -> None:  # noqa: B027 - most devices hold something, those that do not need not say so
        """Release what the device holds (terminal mode, HID handle); safe to call twice."""

    def __enter__(self) -> Device:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
