"""The control benchmark keeps running: a quick pass completes and reports both targets.

Speed itself is judged by the benchmark's printed ratios (`python benchmarks/control.py`), not here.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_control_benchmark_quick_run_reports_both_targets() -> None:
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "control.py"), "--quick"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    targets = [line for line in done.stdout.splitlines() if line.endswith(("PASS", "FAIL"))]
    assert sum(t.startswith("IK step ours/bare") for t in targets) == 1, done.stdout[-2000:]
    assert sum(t.startswith("real-time factor") for t in targets) == 1, done.stdout[-2000:]
