"""One error hierarchy: every roboreel error is a RoboreelError, which `reel` prints as one line with exit 2;
anything else is a bug and keeps its traceback."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import socket
import subprocess
import sys

import pytest

from roboreel.cli.main import main as reel
from roboreel.schemas import transport
from roboreel.schemas.errors import RoboreelError

PACKAGES = ("schemas", "recorder", "replay", "control", "learn", "cli")
#: Error classes without the base (none: a new one that lacks it fails the test).
PENDING: set[str] = set()


def _closed_port() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def _error_classes() -> dict[str, type[BaseException]]:
    """Every public exception class defined in a roboreel module (private ones are signals caught where raised)."""
    found = {}
    for package in PACKAGES:
        root = importlib.import_module(f"roboreel.{package}")
        for info in pkgutil.walk_packages(root.__path__, f"{root.__name__}."):
            if "_pb2" in info.name or info.name.endswith("codegen"):
                continue
            module = importlib.import_module(info.name)
            for name, obj in vars(module).items():
                ours = inspect.isclass(obj) and obj.__module__ == module.__name__ and not name.startswith("_")
                if ours and issubclass(obj, BaseException):
                    found[f"{module.__name__}.{name}"] = obj
    return found


def test_every_roboreel_error_class_derives_from_roboreel_error():
    classes = _error_classes()
    assert len(classes) >= 20, sorted(classes)
    missing = {name for name, cls in classes.items() if not issubclass(cls, RoboreelError)}
    assert missing == PENDING, f"derive these from RoboreelError: {sorted(missing - PENDING)}"


def _one_line_error(capsys, argv: list[str]) -> str:
    assert reel(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("reel: error: "), captured.err
    assert "Traceback" not in captured.err
    return lines[0]


def test_no_router_for_a_remote_recording_is_one_line(capsys, monkeypatch, tmp_path):
    monkeypatch.setattr(transport, "ROUTER_WAIT_S", 0.5)
    argv = ["record", "--robot-remote", "--router", _closed_port(), "--task", "pick_place_cube"]
    line = _one_line_error(capsys, [*argv, "--device", "scripted", "--out", str(tmp_path / "demos")])
    assert "no Zenoh router answers" in line and "reel router" in line
    assert not (tmp_path / "demos").exists(), "nothing was recorded"


def test_no_router_for_a_replay_is_one_line(capsys, monkeypatch, synthetic_dir):
    monkeypatch.setattr(transport, "ROUTER_WAIT_S", 0.5)
    line = _one_line_error(capsys, ["replay", str(synthetic_dir / "ep-0.mcap"), "--router", _closed_port()])
    assert "no Zenoh router answers" in line


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["ls", "{dir}/missing"], "is not a directory of episodes"),
        (["ls", "{dir}", "--where", "bogus = 1"], 'unable to find column "bogus"'),
        (["log", "info", "{dir}/missing.mcap"], "cannot open"),
        (["view", "{dir}/missing.mcap", "-o", "{dir}/x.rrd"], "cannot open"),
        (["task", "show", "pick_place_cub"], "did you mean pick_place_cube"),
        (["replay", "{dir}/ep-0.mcap", "--speed", "-1"], "--speed must be positive"),
        (["record", "--task", "pick_place_cube", "--device", "joystick", "--out", "{dir}/o"], "unknown device"),
        (["record", "--task", "pick_place_cube", "--device", "replay:{dir}/nope.mcap", "--out", "{dir}/o"], "nope"),
    ],
)
def test_user_errors_of_several_commands_are_one_line(argv, says, synthetic_dir, capsys):
    argv = [a.format(dir=synthetic_dir) for a in argv]
    assert says in _one_line_error(capsys, argv)


BUG = """
import sys
import roboreel.cli.ls_cmd as ls_cmd
from roboreel.cli.main import main

def scan(*args, **kwargs):
    raise ZeroDivisionError("a bug inside roboreel")

ls_cmd.scan = scan
sys.exit(main(["ls", sys.argv[1]]))
"""


def test_anything_else_is_a_bug_and_shows_its_traceback(synthetic_dir):
    done = subprocess.run([sys.executable, "-c", BUG, str(synthetic_dir)], capture_output=True, text=True)
    assert done.returncode == 1
    assert "Traceback (most recent call last)" in done.stderr
    assert "ZeroDivisionError: a bug inside roboreel" in done.stderr and "reel: error" not in done.stderr


def test_a_multi_line_message_is_printed_as_one_line(capsys, monkeypatch, synthetic_dir):
    import roboreel.cli.ls_cmd as ls_cmd

    def scan(*args, **kwargs):
        raise RoboreelError("first line\n  second line")

    monkeypatch.setattr(ls_cmd, "scan", scan)
    assert _one_line_error(capsys, ["ls", str(synthetic_dir)]) == "reel: error: first line second line"
