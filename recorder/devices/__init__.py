"""Teleop devices: raw operator input -> ``roboreel.TeleopCommand`` at 20 Hz (ARCHITECTURE.md sections 5, 6).

The recorder drives any device the same way::

    mapping, events = TeleopMapping(), ButtonLatch()
    with DEVICES["keyboard"]() as device:
        every 50 ms:
            cmd = device.poll(now_ns)              # never blocks; None = send nothing this tick
            publish("teleop/command", cmd)
            for button in events.update(cmd.buttons):  # edges: start / success / failure / discard / save
                ...
            exact = device.next_action() if isinstance(device, ActionSource) else None
            space, values, gripper = exact or ("ee_delta", *mapping.to_action(cmd))

``spacemouse`` needs the optional ``hidapi`` package, imported only when the device is made.
"""

from __future__ import annotations

from .base import (
    AXES,
    POLL_HZ,
    ActionSource,
    Button,
    ButtonLatch,
    Device,
    DeviceError,
    ExactAction,
    GripperToggle,
    TeleopCommand,
    TeleopMapping,
    make_command,
)
from .keyboard import KEY_MAP, KeyboardDevice, KeyboardState
from .replay import ReplayDevice
from .spacemouse import AXIS_MAPS, SpaceMouseDevice, SpaceMouseReport, SpaceMouseState, parse_report

#: Device name (as in ``TeleopCommand.device`` and ``--device``) -> class.
DEVICES: dict[str, type[Device]] = {
    "keyboard": KeyboardDevice,
    "spacemouse": SpaceMouseDevice,
    "replay": ReplayDevice,
}

__all__ = [
    "AXES",
    "AXIS_MAPS",
    "DEVICES",
    "KEY_MAP",
    "POLL_HZ",
    "ActionSource",
    "Button",
    "ButtonLatch",
    "Device",
    "DeviceError",
    "ExactAction",
    "GripperToggle",
    "KeyboardDevice",
    "KeyboardState",
    "ReplayDevice",
    "SpaceMouseDevice",
    "SpaceMouseReport",
    "SpaceMouseState",
    "TeleopCommand",
    "TeleopMapping",
    "make_command",
    "parse_report",
]
