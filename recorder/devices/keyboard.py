"""Teleoperation from terminal keys, so a robot can be driven over a plain SSH session.

Key map (also in :data:`KEY_MAP`, for ``--help``), motion in the robot base frame:

==============  ==========================================
w / s           move forward / back (+x / -x)
a / d           move left / right (+y / -y)
r / f           move up / down (+z / -z)
u / o           roll + / - (about x)
i / k           pitch + / - (about y)
j / l           yaw + / - (about z)
space           toggle the gripper
enter           end the episode: success
q               end the episode: failure
backspace / x   discard the episode
n               start an episode
p               save the ring buffer
==============  ==========================================

A terminal sends a key's byte when it is pressed (and repeats it while held, after the
autorepeat delay) but never says when it is released. So a key counts as held, at full
deflection on its axis, for a short *hold window* after its last byte. The window must be
longer than one 20 Hz poll period (50 ms), or a tap could fall between two polls and be
lost; it should stay short, because every tap moves the robot for the whole window.
Holding a key moves for one window, pauses until the terminal's autorepeat starts, then
moves continuously; two taps of a button key inside one window count as one press.

A first-time operator should not have to read this: at the start of each episode the
device prints the map above the recorder's status line (:func:`key_map_text`, made from
the same table the parser reads).

The parsing is :class:`KeyboardState`, fed bytes and timestamps, apart from the terminal
I/O in :class:`KeyboardDevice`, so it is tested on synthetic byte streams.
"""

from __future__ import annotations

import os
import select
import sys
import termios
import tty
from typing import IO

from .base import AXES, Button, Device, GripperToggle, TeleopCommand, make_command

DEFAULT_HOLD_S = 0.15

#: (label, the characters that trigger it, effect: (axis, sign) or a button, help text).
#: The one table that both the parser and the help text read, so they cannot disagree.
_BINDINGS: tuple[tuple[str, str, tuple[str, float] | Button, str], ...] = (
    ("w", "w", ("vx", 1.0), "move forward (+x)"),
    ("s", "s", ("vx", -1.0), "move back (-x)"),
    ("a", "a", ("vy", 1.0), "move left (+y)"),
    ("d", "d", ("vy", -1.0), "move right (-y)"),
    ("r", "r", ("vz", 1.0), "move up (+z)"),
    ("f", "f", ("vz", -1.0), "move down (-z)"),
    ("u", "u", ("wx", 1.0), "roll + (about x)"),
    ("o", "o", ("wx", -1.0), "roll - (about x)"),
    ("i", "i", ("wy", 1.0), "pitch + (about y)"),
    ("k", "k", ("wy", -1.0), "pitch - (about y)"),
    ("j", "j", ("wz", 1.0), "yaw + (about z)"),
    ("l", "l", ("wz", -1.0), "yaw - (about z)"),
    ("space", " ", Button.GRIPPER, "toggle the gripper"),
    ("enter", "\r\n", Button.SUCCESS, "end the episode: success"),
    ("q", "q", Button.FAILURE, "end the episode: failure"),
    ("backspace / x", "\x7f\x08x", Button.DISCARD, "discard the episode"),
    ("n", "n", Button.START, "start an episode"),
    ("p", "p", Button.SAVE, "save the ring buffer"),
)

#: Key label -> what it does, for help text.
KEY_MAP: dict[str, str] = {label: text for label, _chars, _effect, text in _BINDINGS}


def key_map_text(columns: int = 2) -> str:
    """:data:`KEY_MAP` in ``columns`` columns, in binding order (w beside s, a beside d): short enough to stay on
    screen above the status line, and within 80 characters."""
    entries = list(KEY_MAP.items())
    width = [
        (max(len(k) for k, _ in entries[c::columns]), max(len(v) for _, v in entries[c::columns]))
        for c in range(columns)
    ]
    rows = []
    for start in range(0, len(entries), columns):
        cells = entries[start : start + columns]
        row = "    ".join(f"{k:<{width[c][0]}}  {v:<{width[c][1]}}" for c, (k, v) in enumerate(cells))
        rows.append(f"  {row}".rstrip())
    return "\n".join(["keyboard keys:", *rows])


def _key_tables() -> tuple[dict[int, tuple[int, float]], dict[int, Button]]:
    """Byte -> (axis index, sign) and byte -> button, from :data:`_BINDINGS`."""
    axis_keys: dict[int, tuple[int, float]] = {}
    button_keys: dict[int, Button] = {}
    for _label, chars, effect, _text in _BINDINGS:
        for char in chars:
            if isinstance(effect, Button):
                button_keys[ord(char)] = effect
            else:
                axis_keys[ord(char)] = (AXES.index(effect[0]), effect[1])
    return axis_keys, button_keys


_AXIS_KEYS, _BUTTON_KEYS = _key_tables()

_ESC = 0x1B


class KeyboardState:
    """Key bytes in, TeleopCommands out: the whole keyboard logic, without a terminal."""

    def __init__(self, hold_s: float = DEFAULT_HOLD_S, name: str = "keyboard") -> None:
        if hold_s <= 1.0 / 20.0:
            raise ValueError(f"hold window {hold_s} s must exceed one 20 Hz poll period (0.05 s)")
        self.name = name
        self._hold_ns = int(hold_s * 1e9)
        self._axes: list[tuple[float, int]] = [(0.0, 0)] * len(AXES)  # (sign, held until ns)
        self._buttons: dict[Button, int] = {}  # held until ns
        self._gripper = GripperToggle()
        self._pending = b""  # an escape sequence cut between two reads

    def feed(self, data: bytes, now_ns: int) -> None:
        """Take the bytes read at ``now_ns``; each key is held for the hold window from then."""
        data = self._pending + data
        self._pending = b""
        i = 0
        while i < len(data):
            byte = data[i]
            if byte == _ESC:
                end = _escape_end(data, i)
                if end is None:
                    self._pending = data[i:]
                    return
                i = end  # arrows, function keys, Alt+key: not ours, and their letters must not move the robot
                continue
            key = ord(chr(byte).lower()) if byte < 0x80 else byte
            until = now_ns + self._hold_ns
            if key in _AXIS_KEYS:
                axis, sign = _AXIS_KEYS[key]
                self._axes[axis] = (sign, until)  # the last key on an axis wins, as with a stick
            elif key in _BUTTON_KEYS:
                self._buttons[_BUTTON_KEYS[key]] = until
            i += 1

    def command(self, now_ns: int) -> TeleopCommand:
        """The command at ``now_ns``; call once per poll, since the gripper toggles on the press's first poll."""
        axes = [sign if now_ns < until else 0.0 for sign, until in self._axes]
        pressed = [button for button, until in self._buttons.items() if now_ns < until]
        gripper = self._gripper.update(pressed)
        return make_command(self.name, now_ns, axes, pressed, gripper)


def _escape_end(data: bytes, start: int) -> int | None:
    """Index just past the escape sequence at ``start``, or None if it is cut off at the end of ``data``."""
    if start + 1 >= len(data):
        return None
    if data[start + 1] not in b"[O":
        return start + 2  # ESC + one key (Alt+key)
    for j in range(start + 2, len(data)):
        if 0x40 <= data[j] <= 0x7E:  # CSI / SS3 final byte
            return j + 1
    return None


class KeyboardDevice(Device):
    """Reads keys from a terminal (stdin by default) in cbreak mode, without blocking.

    cbreak rather than raw mode: keys arrive one by one without echo, yet Ctrl-C still
    raises KeyboardInterrupt, so an operator can always stop, and the context manager
    then restores the terminal. A stream that is not a terminal (a pipe) is read as is.
    """

    name = "keyboard"

    def __init__(
        self, stream: IO | int = sys.stdin, hold_s: float = DEFAULT_HOLD_S, out: IO[str] | None = None
    ) -> None:
        self.state = KeyboardState(hold_s, self.name)
        self._out = out  # None: sys.stdout when printing, which a live status display may have redirected
        self._fd = stream if isinstance(stream, int) else stream.fileno()
        self._saved: list | None = None
        if os.isatty(self._fd):
            self._saved = termios.tcgetattr(self._fd)
            tty.setcbreak(self._fd, termios.TCSANOW)

    def begin_episode(self) -> None:
        """Prints the key map: through ``sys.stdout`` as it is now, so under ``reel record``'s live status line
        (which redirects it) the map lands above that line rather than through it."""
        out = self._out or sys.stdout
        out.write(key_map_text() + "\n")
        out.flush()

    def poll(self, now_ns: int) -> TeleopCommand:
        """Reads whatever bytes are waiting (never blocks) and returns the command at ``now_ns``."""
        if self._fd >= 0 and select.select([self._fd], [], [], 0.0)[0]:
            self.state.feed(os.read(self._fd, 4096), now_ns)
        return self.state.command(now_ns)

    def close(self) -> None:
        """Gives the terminal back its line editing and echo."""
        if self._saved is not None:
            termios.tcsetattr(self._fd, termios.TCSADRAIN, self._saved)
            self._saved = None
        self._fd = -1
