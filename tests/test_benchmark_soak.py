"""The soak keeps running: a quick pass restarts the robot node, SIGKILLs and recovers the recorder, stops it with
SIGTERM, and reports every target.

Memory growth over time is judged by the full 20-minute soak (`python benchmarks/soak.py`), not here.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_soak_quick_run_survives_its_faults_and_reports_every_target(tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "soak.py"), "--quick", "--dir", str(tmp_path)],
                          capture_output=True, text=True, timeout=400)  # fmt: skip
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    out = done.stdout
    targets = [line for line in out.splitlines() if line.endswith(("PASS", "FAIL"))]
    assert sum(t.startswith(("recorder RSS growth", "robot RSS growth")) for t in targets) == 2, out[-3000:]
    assert any(t.startswith("data lost at the SIGKILL") and t.endswith("PASS") for t in targets), out[-3000:]
    assert any(t.startswith("episodes passing reel log check") and t.endswith("PASS") for t in targets), out[-3000:]
    assert "robot node stopped (SIGTERM, exit 0), restarted" in out, out[-3000:]
    assert "recorder SIGKILLed mid-episode" in out and "recorder stopped (SIGTERM, exit 0)" in out, out[-3000:]
    assert list(tmp_path.iterdir()) == [], "the scratch directory was not removed"
