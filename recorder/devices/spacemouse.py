"""3Dconnexion SpaceMouse through ``hidapi`` (optional: ``pip install hidapi``).

HID input reports, first byte the report id, values little-endian int16:

* older devices (SpaceNavigator, SpaceMouse Pro): id 1 = translation x, y, z (bytes 1..6),
  id 2 = rotation rx, ry, rz (bytes 1..6), each report on its own;
* newer ones (SpaceMouse Wireless, Compact, the universal receiver): one 13-byte id 1
  report, translation then rotation;
* id 3 = buttons as a bitmask (bit 0 the left button, bit 1 the right one).

Any other report (battery level, LEDs) is ignored. Raw values reach about +-350 at full
deflection; they are divided by that and clipped to [-1, 1].

The sensor's own axes are x to the operator's right, y towards the operator and z down,
rotations right-handed about those axes. :data:`AXIS_MAPS` turns them into the robot
base frame (x forward, y left, z up) for where the operator stands:

==========  ===============================  ==============================
robot axis  ``facing`` (default)             ``behind``
==========  ===============================  ==============================
vx, wx      +y, +ry (towards the operator)   -y, -ry (away from the operator)
vy, wy      +x, +rx (operator's right)       -x, -rx (operator's left)
vz, wz      -z, -rz (up)                     -z, -rz (up)
==========  ===============================  ==============================

``facing`` is the operator in front of the robot, looking at it as the usual front
camera does (robosuite's convention); ``behind`` is the operator looking where the robot
looks. Both are proper rotations, so rotations follow translations. Pass your own table
(robot axis -> (device axis, sign)) for a device that differs. Left button = gripper
toggle, right button = success.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from .base import AXES, Button, Device, DeviceError, GripperToggle, TeleopCommand, make_command

FULL_SCALE = 350.0
RAW_AXES: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz")

AxisMap = Mapping[str, tuple[str, float]]

AXIS_MAPS: dict[str, AxisMap] = {
    "facing": {
        "vx": ("y", 1.0),
        "vy": ("x", 1.0),
        "vz": ("z", -1.0),
        "wx": ("ry", 1.0),
        "wy": ("rx", 1.0),
        "wz": ("rz", -1.0),
    },
    "behind": {
        "vx": ("y", -1.0),
        "vy": ("x", -1.0),
        "vz": ("z", -1.0),
        "wx": ("ry", -1.0),
        "wy": ("rx", -1.0),
        "wz": ("rz", -1.0),
    },
}

#: Button bit -> button name.
DEFAULT_BUTTONS: dict[int, str] = {0: Button.GRIPPER, 1: Button.SUCCESS}

VENDOR_3DCONNEXION = 0x256F
VENDOR_LOGITECH = 0x046D  # the older, Logitech-made devices

#: (vendor id, product id) -> model. Logitech makes ordinary mice too, hence a list of models, not of vendors.
KNOWN_DEVICES: dict[tuple[int, int], str] = {
    (VENDOR_LOGITECH, 0xC626): "SpaceNavigator",
    (VENDOR_LOGITECH, 0xC627): "SpaceExplorer",
    (VENDOR_LOGITECH, 0xC628): "SpaceNavigator for Notebooks",
    (VENDOR_LOGITECH, 0xC629): "SpacePilot Pro",
    (VENDOR_LOGITECH, 0xC62B): "SpaceMouse Pro",
    (VENDOR_3DCONNEXION, 0xC62E): "SpaceMouse Wireless (cable)",
    (VENDOR_3DCONNEXION, 0xC62F): "SpaceMouse Wireless (receiver)",
    (VENDOR_3DCONNEXION, 0xC631): "SpaceMouse Pro Wireless (cable)",
    (VENDOR_3DCONNEXION, 0xC632): "SpaceMouse Pro Wireless (receiver)",
    (VENDOR_3DCONNEXION, 0xC633): "SpaceMouse Enterprise",
    (VENDOR_3DCONNEXION, 0xC635): "SpaceMouse Compact",
    (VENDOR_3DCONNEXION, 0xC652): "Universal Receiver",
}

# Reports come at up to a few hundred per second; all waiting ones are read each poll so
# the command never lags, but never unboundedly, so a misbehaving device cannot stall a tick.
_MAX_REPORTS_PER_POLL = 256


@dataclass(frozen=True)
class SpaceMouseReport:
    """What one HID report says; None for what it does not say (each report carries only part of the state)."""

    translation: tuple[int, int, int] | None = None
    rotation: tuple[int, int, int] | None = None
    buttons: int | None = None


def parse_report(data: bytes) -> SpaceMouseReport:
    """Decode one HID input report (both layouts); unknown or short reports say nothing."""
    if len(data) < 2:
        return SpaceMouseReport()
    report_id, body = data[0], data[1:]
    if report_id == 1 and len(body) >= 12:
        values = struct.unpack_from("<6h", body)
        return SpaceMouseReport(translation=values[:3], rotation=values[3:])
    if report_id == 1 and len(body) >= 6:
        return SpaceMouseReport(translation=struct.unpack_from("<3h", body))
    if report_id == 2 and len(body) >= 6:
        return SpaceMouseReport(rotation=struct.unpack_from("<3h", body))
    if report_id == 3:
        return SpaceMouseReport(buttons=int.from_bytes(body, "little"))
    return SpaceMouseReport()


class SpaceMouseState:
    """The device state accumulated from reports, as TeleopCommands: the SpaceMouse logic without USB.

    The state persists between reports because the device only reports changes: a held
    deflection produces no new report once it is steady.
    """

    def __init__(
        self,
        axes: AxisMap | str = "facing",
        buttons: Mapping[int, str] = DEFAULT_BUTTONS,
        name: str = "spacemouse",
    ) -> None:
        table = AXIS_MAPS[axes] if isinstance(axes, str) else axes
        if set(table) != set(AXES) or any(raw not in RAW_AXES for raw, _sign in table.values()):
            raise ValueError(f"axis map must map each of {AXES} to one of {RAW_AXES}, got {dict(table)}")
        self.name = name
        self._index = np.array([RAW_AXES.index(table[axis][0]) for axis in AXES])
        self._sign = np.array([float(table[axis][1]) for axis in AXES])
        self._buttons = dict(buttons)
        self._raw = np.zeros(6)
        self._mask = 0
        self._gripper = GripperToggle()

    def feed(self, data: bytes) -> None:
        """Take one HID report."""
        report = parse_report(data)
        if report.translation is not None:
            self._raw[:3] = report.translation
        if report.rotation is not None:
            self._raw[3:] = report.rotation
        if report.buttons is not None:
            self._mask = report.buttons

    def command(self, now_ns: int) -> TeleopCommand:
        """The command at ``now_ns``; call once per poll, since the gripper toggles on the press's first poll."""
        deflection = np.clip(self._raw / FULL_SCALE, -1.0, 1.0)
        axes = self._sign * deflection[self._index]
        pressed = [name for bit, name in self._buttons.items() if self._mask >> bit & 1]
        gripper = self._gripper.update(pressed)
        return make_command(self.name, now_ns, axes, pressed, gripper)


def import_hid() -> ModuleType:
    """hidapi's ``hid`` module, or an error that says how to get it (it is an optional extra)."""
    try:
        import hid
    except ImportError as exc:
        raise DeviceError(
            "the spacemouse device needs hidapi: pip install hidapi "
            "(on Linux also read access to /dev/hidraw*, e.g. a udev rule for vendor 256f / 046d)"
        ) from exc
    if not hasattr(hid, "device"):
        raise DeviceError(f"the `hid` module at {hid.__file__} is not hidapi's: pip uninstall hid; pip install hidapi")
    return hid


def find_spacemouse(
    devices: Iterable[Mapping[str, Any]], vendor_id: int | None = None, product_id: int | None = None
) -> tuple[int, int]:
    """(vendor id, product id) of the first listed SpaceMouse, or of the one asked for."""
    seen = []
    for info in devices:
        vid, pid = info["vendor_id"], info["product_id"]
        seen.append(f"{vid:04x}:{pid:04x}")
        wanted = (vendor_id is None or vid == vendor_id) and (product_id is None or pid == product_id)
        named = vendor_id is not None and product_id is not None
        if wanted and (named or (vid, pid) in KNOWN_DEVICES):
            return vid, pid
    raise DeviceError(
        f"no SpaceMouse among the HID devices ({', '.join(seen) or 'none'}); plug it in, check read access "
        "to /dev/hidraw*, or name it with vendor_id / product_id"
    )


class SpaceMouseDevice(Device):
    """The first SpaceMouse found, read without blocking."""

    name = "spacemouse"

    def __init__(
        self,
        axes: AxisMap | str = "facing",
        buttons: Mapping[int, str] = DEFAULT_BUTTONS,
        *,
        vendor_id: int | None = None,
        product_id: int | None = None,
        hid_module: ModuleType | None = None,
    ) -> None:
        hid = hid_module if hid_module is not None else import_hid()
        self.state = SpaceMouseState(axes, buttons, self.name)
        self.vendor_id, self.product_id = find_spacemouse(hid.enumerate(), vendor_id, product_id)
        self._handle = hid.device()
        self._handle.open(self.vendor_id, self.product_id)
        self._handle.set_nonblocking(1)

    def poll(self, now_ns: int) -> TeleopCommand:
        """Reads every waiting report and returns the command at ``now_ns``."""
        for _ in range(_MAX_REPORTS_PER_POLL):
            data = self._handle.read(64) if self._handle is not None else None
            if not data:
                break
            self.state.feed(bytes(data))
        return self.state.command(now_ns)

    def close(self) -> None:
        """Releases the HID handle so another process (or a new device object) can open it."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None
