"""Teleop devices: ee_delta mapping, button edges, keyboard (bytes and a real pty), SpaceMouse HID reports, replay."""

from __future__ import annotations

import io
import json
import os
import re
import struct
import sys
import termios
import time
from pathlib import Path

import numpy as np
import pytest

from roboreel.recorder.devices import (
    AXES,
    DEVICES,
    KEY_MAP,
    ActionSource,
    Button,
    ButtonLatch,
    DeviceError,
    GripperToggle,
    KeyboardDevice,
    KeyboardState,
    ReplayDevice,
    SpaceMouseDevice,
    SpaceMouseState,
    TeleopMapping,
    make_command,
    parse_report,
)
from roboreel.recorder.devices.spacemouse import RAW_AXES, find_spacemouse, import_hid
from roboreel.recorder.episode_writer import EpisodeWriter
from roboreel.recorder.operators import DeviceOperator
from roboreel.replay.actions import recorded_actions
from roboreel.schemas import codec
from roboreel.schemas.episode_meta import EpisodeMetadata
from roboreel.schemas.messages import Action, TeleopCommand

T0 = 1_700_000_000_000_000_000
MS = 1_000_000
DATA = Path(__file__).parent / "data" / "devices"


def _cmd(device: str = "test", gripper: float = -1.0, **axes: float) -> TeleopCommand:
    return make_command(device, T0, [axes.get(name, 0.0) for name in AXES], [], gripper)


def _axes(cmd: TeleopCommand) -> list[float]:
    return [getattr(cmd, name) for name in AXES]


# --- mapping -------------------------------------------------------------------------------------


def test_mapping_scales_full_deflection_to_one_step_per_axis():
    values, gripper = TeleopMapping().to_action(_cmd(vx=1.0, vy=-1.0, vz=0.0, wx=1.0, wy=0.0, wz=-1.0, gripper=1.0))
    assert values.shape == (6,)
    np.testing.assert_allclose(values, [0.01, -0.01, 0.0, 0.05, 0.0, -0.05])
    assert gripper == 1.0
    assert TeleopMapping().to_action(_cmd(gripper=-3.0))[1] == -1.0, "gripper clipped to [-1, 1]"
    custom, _ = TeleopMapping(translation_scale=0.02, rotation_scale=0.2, deadband=0.0).to_action(
        _cmd(vx=0.5, wz=-0.25)
    )
    np.testing.assert_allclose(custom, [0.01, 0.0, 0.0, 0.0, 0.0, -0.05])


def test_deadband_is_per_axis_and_motion_starts_smoothly_at_its_edge():
    mapping = TeleopMapping(deadband=0.1)
    values, _ = mapping.to_action(_cmd(vx=0.09, vy=0.11, vz=-0.55, wx=-0.05, wy=3.0))
    assert values[0] == 0.0 and values[3] == 0.0, "inside the deadband"
    assert 0.0 < values[1] < 0.01 * 0.02, "just past the edge moves a little, not a jump to 10% of the scale"
    assert values[2] == pytest.approx(-0.01 * 0.5), "halfway between edge and full deflection is half the scale"
    assert values[4] == pytest.approx(0.05), "over-deflection is clipped to one full step"


@pytest.mark.parametrize("axis", ["vy", "wz", "gripper"])
def test_nan_input_is_rejected_naming_device_and_axis(axis):
    cmd = _cmd(device="spacemouse")
    setattr(cmd, axis, float("nan"))
    with pytest.raises(ValueError, match=rf"'spacemouse'.*'{axis}'"):
        TeleopMapping().to_action(cmd)


def test_to_device_is_the_inverse_of_to_action_within_range():
    mapping = TeleopMapping()
    wanted = np.array([0.004, -0.01, 0.0, 0.02, -0.001, 0.05])
    deflection = mapping.to_device(wanted)
    assert np.all(np.abs(deflection) <= 1.0)
    values, _ = mapping.to_action(make_command("x", T0, deflection, [], 0.0))
    np.testing.assert_allclose(values, wanted, atol=1e-12)


# --- buttons -------------------------------------------------------------------------------------


def test_button_latch_fires_once_per_press():
    latch = ButtonLatch()
    assert latch.update(["success"]) == {"success"}
    assert latch.update(["success"]) == frozenset(), "held: no second event"
    assert latch.update(["success", "save"]) == {"save"}
    assert latch.update([]) == frozenset()
    assert latch.update(["success"]) == {"success"}, "pressed again after a release"


def test_gripper_toggles_on_the_press_edge_only():
    toggle = GripperToggle()
    assert toggle.update([]) == -1.0
    assert [toggle.update([Button.GRIPPER]) for _ in range(3)] == [1.0, 1.0, 1.0]
    assert toggle.update([]) == 1.0
    assert toggle.update([Button.GRIPPER]) == -1.0


# --- keyboard: the byte-level state --------------------------------------------------------------


def test_key_is_held_for_the_hold_window_then_released():
    kb = KeyboardState(hold_s=0.15)
    kb.feed(b"w", T0)
    assert kb.command(T0).vx == 1.0
    assert kb.command(T0 + 140 * MS).vx == 1.0
    assert kb.command(T0 + 150 * MS).vx == 0.0
    kb.feed(b"w", T0 + 200 * MS)  # autorepeat extends the hold from the latest byte
    assert kb.command(T0 + 340 * MS).vx == 1.0
    longer = KeyboardState(hold_s=0.5)
    longer.feed(b"r", T0)
    assert longer.command(T0 + 400 * MS).vz == 1.0
    with pytest.raises(ValueError, match="poll period"):
        KeyboardState(hold_s=0.04)


@pytest.mark.parametrize(
    ("key", "axis", "sign"),
    [
        (b"w", "vx", 1),
        (b"s", "vx", -1),
        (b"a", "vy", 1),
        (b"d", "vy", -1),
        (b"r", "vz", 1),
        (b"f", "vz", -1),
        (b"u", "wx", 1),
        (b"o", "wx", -1),
        (b"i", "wy", 1),
        (b"k", "wy", -1),
        (b"j", "wz", 1),
        (b"l", "wz", -1),
        (b"W", "vx", 1),
    ],
)
def test_each_motion_key_deflects_its_axis_only(key, axis, sign):
    kb = KeyboardState()
    kb.feed(key, T0)
    cmd = kb.command(T0)
    assert _axes(cmd) == [float(sign) if name == axis else 0.0 for name in AXES]
    assert list(cmd.buttons) == []


@pytest.mark.parametrize(
    ("key", "button"),
    [(b"\r", "success"), (b"\n", "success"), (b"\x7f", "discard"), (b"\x08", "discard"), (b"x", "discard"),
     (b"n", "start"), (b"p", "save"), (b"q", "failure"), (b" ", "gripper")],
)  # fmt: skip
def test_each_button_key_presses_its_button(key, button):
    kb = KeyboardState()
    kb.feed(key, T0)
    cmd = kb.command(T0)
    assert list(cmd.buttons) == [button]
    assert _axes(cmd) == [0.0] * 6


def test_key_map_lists_every_binding_for_help():
    assert set(KEY_MAP) == {*"wsadrfuoikjl", "space", "enter", "q", "backspace / x", "n", "p"}
    assert KEY_MAP["enter"] == "end the episode: success"


def test_space_toggles_the_gripper_once_per_press_even_across_polls():
    kb, events = KeyboardState(), ButtonLatch()
    assert kb.command(T0).gripper == -1.0
    kb.feed(b" ", T0)
    polls = [kb.command(T0 + i * 50 * MS) for i in range(4)]  # 0..150 ms: pressed for three polls
    assert [c.gripper for c in polls] == [1.0, 1.0, 1.0, 1.0]
    assert [bool(events.update(c.buttons)) for c in polls] == [True, False, False, False]
    kb.feed(b" ", T0 + 300 * MS)
    assert kb.command(T0 + 300 * MS).gripper == -1.0


def test_escape_sequences_never_move_the_robot_even_split_across_reads():
    kb = KeyboardState()
    kb.feed(b"\x1b[A\x1b[1;5D", T0)  # up arrow, ctrl+left: their final bytes are letters of motion keys
    kb.feed(b"\x1b[", T0)
    kb.feed(b"D" + b"s", T0)
    assert _axes(kb.command(T0)) == [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0], "only the s after the sequences"


# --- keyboard: a real terminal -------------------------------------------------------------------


def _poll_until(device: KeyboardDevice, check, timeout_s: float = 2.0) -> TeleopCommand:
    """The pty hands bytes over asynchronously; poll like the recorder does until they arrive."""
    deadline = time.monotonic() + timeout_s
    while True:
        cmd = device.poll(time.monotonic_ns())
        if check(cmd) or time.monotonic() > deadline:
            return cmd
        time.sleep(0.005)


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX terminals only")
def test_keyboard_device_reads_a_pty_in_cbreak_mode_and_restores_it():
    master, slave = os.openpty()
    try:
        original = termios.tcgetattr(slave)
        with os.fdopen(slave, "rb", buffering=0, closefd=False) as stream:
            device = KeyboardDevice(stream)
            lflag = termios.tcgetattr(slave)[3]
            assert not lflag & (termios.ECHO | termios.ICANON), "keys must arrive one by one, unechoed"
            assert device.poll(time.monotonic_ns()).vx == 0.0, "nothing typed: poll returns at once"
            os.write(master, b"a")
            assert _poll_until(device, lambda c: c.vy == 1.0).vy == 1.0
            os.write(master, b"\r")  # Enter, through the terminal's own line discipline
            assert "success" in _poll_until(device, lambda c: "success" in c.buttons).buttons
            device.close()
            assert termios.tcgetattr(slave) == original
            with pytest.raises(RuntimeError, match="boom"), KeyboardDevice(stream):
                assert termios.tcgetattr(slave)[3] & termios.ECHO == 0
                raise RuntimeError("boom")
            assert termios.tcgetattr(slave) == original, "restored when the recording loop raises"
    finally:
        os.close(master)
        os.close(slave)


def test_keyboard_device_reads_a_pipe_without_a_terminal():
    read_end, write_end = os.pipe()
    try:
        with KeyboardDevice(read_end) as device:
            os.write(write_end, b"f")
            assert device.poll(T0).vz == -1.0
    finally:
        os.close(read_end)
        os.close(write_end)


#: How an operator names the keys whose bytes are not their names.
_KEY_NAMES = {" ": "space", "\r": "enter", "\n": "enter", "\x7f": "backspace", "\x08": "backspace"}


def _keys_the_device_reacts_to(device: KeyboardDevice, write_end: int) -> set[str]:
    """Type every byte but ESC into the device, one at a time, each after the last one's hold window: the names
    of those that moved an axis or pressed a button (lower case: the device reads W as w)."""
    keys = set()
    for i, byte in enumerate(b for b in range(256) if b != 0x1B):
        os.write(write_end, bytes([byte]))
        cmd = device.poll(T0 + i * 1_000 * MS)
        if any(_axes(cmd)) or list(cmd.buttons):
            keys.add(_KEY_NAMES.get(chr(byte), chr(byte)).lower())
    return keys


def test_the_operator_sees_the_key_map_of_every_key_the_device_binds_at_each_episode_start():
    read_end, write_end = os.pipe()
    out = io.StringIO()
    try:
        with KeyboardDevice(read_end, out=out) as device:
            operator = DeviceOperator(device)
            operator.begin(0, {"control_hz": 20.0})
            shown = out.getvalue()
            bound = _keys_the_device_reacts_to(device, write_end)
            operator.begin(1, {"control_hz": 20.0})
    finally:
        os.close(read_end)
        os.close(write_end)
    assert shown.startswith("keyboard keys:\n") and out.getvalue() == shown * 2, "printed once per episode"
    assert max(map(len, shown.splitlines())) <= 80, "fits a terminal"
    for label, text in KEY_MAP.items():
        assert re.search(rf"(^|  ){re.escape(label)}  +{re.escape(text)}( |$)", shown, re.M), (label, shown)
    listed = {key for label in KEY_MAP for key in label.split(" / ")}
    assert bound == listed, f"keys bound but not shown: {bound - listed}; shown but not bound: {listed - bound}"
    assert len(bound) == 19


# --- SpaceMouse ----------------------------------------------------------------------------------

TRANSLATION = (175, -350, 700)
ROTATION = (35, -70, 350)
# The recorded deflection under the default "facing" map: vx=+y, vy=+x, vz=-z, wx=+ry, wy=+rx, wz=-rz, /350, clipped.
FACING = [-1.0, 0.5, -1.0, -0.2, 0.1, -1.0]


def _recorded(session: str) -> list[bytes]:
    return [bytes.fromhex(h) for h in json.loads((DATA / "spacemouse_reports.json").read_text())[session]["reports"]]


def test_recorded_reports_are_what_the_two_layouts_look_like():
    split, combined = _recorded("split"), _recorded("combined")
    assert split[0] == b"\x01" + struct.pack("<3h", *TRANSLATION) and len(split[0]) == 7
    assert split[1] == b"\x02" + struct.pack("<3h", *ROTATION)
    assert combined[0] == b"\x01" + struct.pack("<6h", *TRANSLATION, *ROTATION) and len(combined[0]) == 13


def test_parse_report_reads_both_layouts_and_buttons():
    split, combined = _recorded("split"), _recorded("combined")
    assert parse_report(split[0]).translation == TRANSLATION and parse_report(split[0]).rotation is None
    assert parse_report(split[1]).rotation == ROTATION and parse_report(split[1]).translation is None
    both = parse_report(combined[0])
    assert (both.translation, both.rotation, both.buttons) == (TRANSLATION, ROTATION, None)
    assert parse_report(bytes.fromhex("030300")).buttons == 0b11
    assert parse_report(combined[1]) == parse_report(b"\x01\x00") == parse_report(b"") == type(both)()


@pytest.mark.parametrize("session", ["split", "combined"])
def test_recorded_session_gives_mapped_axes_and_edge_triggered_buttons(session):
    state, events = SpaceMouseState(), ButtonLatch()
    reports = _recorded(session)
    motion = reports[:-3]
    for report in motion:
        state.feed(report)
    cmd = state.command(T0)
    assert cmd.device == "spacemouse" and codec.to_ns(cmd.timestamp) == T0
    np.testing.assert_allclose(_axes(cmd), FACING)
    assert (list(cmd.buttons), cmd.gripper) == ([], -1.0)
    assert not events.update(cmd.buttons)

    left_down, released, right_down = reports[-3:]
    state.feed(left_down)
    polls = [state.command(T0 + i) for i in range(3)]  # the button is held over three polls
    assert [list(c.buttons) for c in polls] == [["gripper"]] * 3
    assert [c.gripper for c in polls] == [1.0, 1.0, 1.0], "toggled once, on the edge"
    assert [events.update(c.buttons) for c in polls] == [{"gripper"}, set(), set()]
    np.testing.assert_allclose(_axes(polls[-1]), FACING, err_msg="a button report leaves the axes as they were")
    state.feed(released)
    state.feed(right_down)
    cmd = state.command(T0 + 10)
    assert list(cmd.buttons) == ["success"] and events.update(cmd.buttons) == {"success"}
    assert cmd.gripper == 1.0, "the gripper stays closed after its button is released"


def test_axis_map_can_be_chosen_or_overridden():
    behind = SpaceMouseState("behind")
    behind.feed(_recorded("combined")[0])
    np.testing.assert_allclose(_axes(behind.command(T0)), [1.0, -0.5, -1.0, 0.2, -0.1, -1.0])
    identity = SpaceMouseState({axis: (raw, 1.0) for axis, raw in zip(AXES, RAW_AXES, strict=True)})
    identity.feed(_recorded("combined")[0])
    np.testing.assert_allclose(_axes(identity.command(T0)), [0.5, -1.0, 1.0, 0.1, -0.2, 1.0])
    with pytest.raises(ValueError, match="axis map"):
        SpaceMouseState({"vx": ("y", 1.0)})


class _FakeHandle:
    def __init__(self, reports: list[bytes]) -> None:
        self.reports = [list(r) for r in reports]  # hidapi returns lists of ints
        self.opened: tuple[int, int] | None = None
        self.nonblocking = 0
        self.closed = False

    def open(self, vid: int, pid: int) -> None:
        self.opened = (vid, pid)

    def set_nonblocking(self, flag: int) -> None:
        self.nonblocking = flag

    def read(self, size: int) -> list[int]:
        return self.reports.pop(0) if self.reports else []

    def close(self) -> None:
        self.closed = True


class _FakeHid:
    """Stands in for hidapi's module: a Logitech mouse first, then a SpaceMouse Compact."""

    def __init__(self, reports: list[bytes]) -> None:
        self.handle = _FakeHandle(reports)

    @staticmethod
    def enumerate() -> list[dict]:
        return [{"vendor_id": 0x046D, "product_id": 0xC52B}, {"vendor_id": 0x256F, "product_id": 0xC635}]

    def device(self) -> _FakeHandle:
        return self.handle


def test_spacemouse_device_opens_the_spacemouse_and_drains_all_waiting_reports():
    hid = _FakeHid(_recorded("combined")[:3])
    with SpaceMouseDevice(hid_module=hid) as device:  # type: ignore[arg-type]
        assert hid.handle.opened == (0x256F, 0xC635), "the Logitech mouse is not a SpaceMouse"
        assert hid.handle.nonblocking == 1
        cmd = device.poll(T0)
        assert hid.handle.reports == []
        np.testing.assert_allclose(_axes(cmd), FACING)
        assert cmd.gripper == 1.0
        assert device.poll(T0 + 50 * MS).gripper == 1.0, "no new report: state holds"
    assert hid.handle.closed


def test_spacemouse_lookup_and_missing_hidapi_say_what_to_do(monkeypatch):
    with pytest.raises(OSError, match="046d:c52b"):
        find_spacemouse([{"vendor_id": 0x046D, "product_id": 0xC52B}])
    assert find_spacemouse(_FakeHid.enumerate(), vendor_id=0x046D, product_id=0xC52B) == (0x046D, 0xC52B)
    monkeypatch.setitem(sys.modules, "hid", None)
    with pytest.raises(DeviceError, match="pip install hidapi"):
        import_hid()


# --- replay --------------------------------------------------------------------------------------

RECORDED = [
    ([0.004, 0.0, -0.002, 0.0, 0.01, 0.0], -1.0),
    ([0.0, 0.01, 0.0, -0.05, 0.0, 0.0], 1.0),
    ([0.001, 0.002, 0.003, 0.004, 0.005, 0.006], 1.0),
]


def _episode(tmp_path: Path, outcome: str) -> Path:
    meta = EpisodeMetadata(episode_id=f"teleop-{outcome}", source="teleop", created_ns=T0)
    writer = EpisodeWriter(tmp_path, meta)
    for i, (values, gripper) in enumerate(RECORDED):
        action = Action(space="ee_delta", values=values, gripper=gripper, source="teleop")
        codec.set_ns(action.timestamp, T0 + i * 50 * MS)
        writer.write("panda/action", action, log_time=T0 + i * 50 * MS)
        writer.write("teleop/command", _cmd(vx=9.0), log_time=T0 + i * 50 * MS)  # another topic: not replayed
    return writer.close(outcome)


def test_replay_plays_actions_in_order_then_holds_the_recorded_outcome(tmp_path):
    device = ReplayDevice(*recorded_actions(_episode(tmp_path, "failure")))
    assert isinstance(device, ActionSource)
    assert device.next_action() is None, "nothing before the first poll"
    mapping, events = TeleopMapping(), ButtonLatch()
    for i, (values, gripper) in enumerate(RECORDED):
        cmd = device.poll(T0 + i)
        exact = device.next_action()
        assert exact == ("ee_delta", tuple(values), gripper)
        assert device.next_action() == exact, "asking twice does not skip an action"
        mapped, mapped_gripper = mapping.to_action(cmd)
        np.testing.assert_allclose(mapped, values, atol=1e-12, err_msg="teleop/command agrees with the action")
        assert (mapped_gripper, list(cmd.buttons), cmd.device) == (gripper, [], "replay")
        assert not events.update(cmd.buttons)
    ends = [device.poll(T0 + 10 + i) for i in range(2)]
    assert device.next_action() is None
    assert [list(c.buttons) for c in ends] == [["failure"], ["failure"]]
    assert [events.update(c.buttons) for c in ends] == [{"failure"}, set()], "one end event"
    assert ends[0].gripper == 1.0 and _axes(ends[0]) == [0.0] * 6, "holds still, keeps what it grasped"


@pytest.mark.parametrize(
    ("outcome", "button"), [("success", "success"), ("discarded", "discard"), ("unknown", "success")]
)
def test_replay_ends_with_the_button_of_the_recorded_outcome(tmp_path, outcome, button):
    device = ReplayDevice(*recorded_actions(_episode(tmp_path, outcome)))
    commands = [device.poll(T0 + i) for i in range(len(RECORDED) + 1)]
    assert [list(c.buttons) for c in commands] == [[]] * len(RECORDED) + [[button]]


def test_device_names_match_their_registry_keys():
    assert {name: cls.name for name, cls in DEVICES.items()} == {name: name for name in DEVICES}
