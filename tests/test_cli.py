"""The `reel` command: real --help everywhere, info/check/recover on real files, exit codes scripts can use."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from roboreel.cli.main import main as reel


@pytest.mark.parametrize("argv", [[], ["log"], ["log", "info"], ["log", "check"], ["log", "recover"], ["ls"]])
def test_every_command_has_help(argv, capsys):
    with pytest.raises(SystemExit) as done:
        reel([*argv, "--help"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: reel") and len(out.splitlines()) > 3


def test_console_script_is_installed():
    done = subprocess.run([sys.executable, "-m", "roboreel.cli.main", "--version"], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.startswith("roboreel ")


def test_log_info_json(synthetic_dir, capsys):
    assert reel(["log", "info", str(synthetic_dir / "ep-0.mcap"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["episode"]["episode_id"] == "ep-0" and info["indexed"] is True
    topics = {t["topic"]: t for t in info["topics"]}
    assert topics["panda/joint_states"]["count"] == 100
    assert topics["panda/joint_states"]["rate_hz"] == pytest.approx(100, rel=0.01)
    assert info["attachments"][0]["name"] == "task.yaml"


def test_log_info_table(synthetic_dir, capsys):
    assert reel(["log", "info", str(synthetic_dir / "ep-0.mcap")]) == 0
    out = capsys.readouterr().out
    assert "panda/cameras/agentview/rgb/compressed" in out and "foxglove.CompressedImage" in out
    assert "synthetic_lift" in out


def test_log_check_ok_and_failing(synthetic_dir, capsys):
    assert reel(["log", "check", str(synthetic_dir / "ep-0.mcap")]) == 0
    assert "OK" in capsys.readouterr().out
    data = (synthetic_dir / "ep-0.mcap").read_bytes()
    part = synthetic_dir / "cut.mcap.part"
    part.write_bytes(data[: len(data) * 2 // 3])
    assert reel(["log", "check", str(part), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert not report["ok"] and any("reel log recover" in p["fix"] for p in report["problems"])
    assert reel(["log", "check", str(synthetic_dir / "ep-0.mcap"), str(part)]) == 1  # one bad file fails the lot
    assert "1 of 2 files OK" in capsys.readouterr().out


def test_log_recover_then_check(synthetic_dir, tmp_path, capsys):
    data = (synthetic_dir / "ep-0.mcap").read_bytes()
    part = synthetic_dir / "cut.mcap.part"
    part.write_bytes(data[: len(data) * 2 // 3])
    out = tmp_path / "fixed.mcap"
    assert reel(["log", "recover", str(part), "-o", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["kept_messages"] > 0 and report["output"] == str(out)
    assert reel(["log", "recover", str(part), "-o", str(out)]) == 2, "refuses to overwrite"
    assert "already exists" in capsys.readouterr().err
    assert reel(["log", "check", str(out)]) == 0
