"""A teleop device (keyboard, SpaceMouse, an earlier episode) as the operator of a recording session.

Each control step the device is polled once (it never blocks): its raw input is recorded
on ``teleop/command``, mapped to an ``ee_delta`` action with the configured scales (a
replay sends the exact recorded action instead), and its buttons, turned from levels into
presses, end the episode: success, failure, discard, or save the ring buffer. Episodes
start at the robot's reset, so the ``start`` button needs no action here.

A person needs real time: a robot in lock-step waits for its operator, so a hand-held device
answers at most once per control period and the loop runs at the person's pace, whatever
the robot's ``--speed``. A replay answers as fast as the robot asks.
"""

from __future__ import annotations

import time

import numpy as np

from ..schemas.command import Command
from ..schemas.operator import Decision, Observation
from .devices.base import ActionSource, Button, ButtonLatch, Device, TeleopMapping

#: Presses that end the episode (or save the ring buffer), first match wins.
_EVENTS = (Button.DISCARD, Button.FAILURE, Button.SUCCESS, Button.SAVE)


class DeviceOperator:
    def __init__(self, device: Device, mapping: TeleopMapping | None = None) -> None:
        self.device = device
        self.mapping = mapping or TeleopMapping()
        self.name = device.name
        self.source = "replay" if isinstance(device, ActionSource) else "teleop"
        self._latch = ButtonLatch()
        self._period_ns = 0
        self._due_ns = 0
        self.bad_inputs = 0  # NaN or inf from the device: held still, never sent
        self.last_error = ""

    def begin(self, seed: int, info: dict) -> None:
        self._latch = ButtonLatch()
        self.device.begin_episode()
        if not isinstance(self.device, ActionSource):
            self._period_ns = round(1e9 / float(info.get("control_hz", 20.0)))
        self._due_ns = time.monotonic_ns()

    def _pace(self) -> None:
        """Wait for the next control period of a person's time (never to catch up on periods already past)."""
        if not self._period_ns:
            return
        self._due_ns += self._period_ns
        wait = self._due_ns - time.monotonic_ns()
        if wait > 0:
            time.sleep(wait / 1e9)
        else:
            self._due_ns = time.monotonic_ns()

    def act(self, observation: Observation) -> Decision:
        self._pace()
        cmd = self.device.poll(time.time_ns())
        if cmd is None:
            return Decision()
        pressed = self._latch.update(cmd.buttons)
        event = next((str(b) for b in _EVENTS if b in pressed), None)
        exact = self.device.next_action() if isinstance(self.device, ActionSource) else None
        if exact is not None:
            command = Command(exact.space, np.asarray(exact.values, dtype=float), exact.gripper)
        else:
            try:
                values, gripper = self.mapping.to_action(cmd)
            except ValueError as exc:
                self.bad_inputs += 1
                self.last_error = str(exc)
                return Decision(teleop=cmd, event=event)
            command = Command("ee_delta", values, gripper)
        return Decision(command=command, teleop=cmd, event=event)

    def close(self) -> None:
        self.device.close()
