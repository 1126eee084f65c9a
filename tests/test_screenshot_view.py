"""scripts/screenshot_view.py without Chromium (as in CI): one line that says how to install it, and nothing started.

The capture itself needs Chromium and a minute or two of SwiftShader rendering, so it is run by hand (README,
"Screenshots"), never by `make test`.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "screenshot_view.py"


def _run(*args: str, path: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PATH": str(path)}  # a PATH with no chromium on it
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True, env=env, timeout=60)


def test_missing_chromium_is_one_line_naming_the_install(tmp_path):
    episode = tmp_path / "episode.mcap"
    episode.write_bytes(b"")
    done = _run(str(episode), str(tmp_path / "out.png"), path=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "screenshot_view: error: chromium is not installed (not on PATH): install it with `apt-get install -y chromium`"
    ]
    assert not (tmp_path / "out.png").exists()


def test_a_missing_episode_is_named(tmp_path):
    done = _run(str(tmp_path / "nope.mcap"), str(tmp_path / "out.png"), path=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip() == f"screenshot_view: error: {tmp_path / 'nope.mcap'}: no such episode file"
