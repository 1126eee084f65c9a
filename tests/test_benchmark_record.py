"""The recording benchmark keeps running: a quick pass completes and reports every target.

Speed itself is judged by the benchmark's printed ratios (`python benchmarks/record.py`), not here.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_record_benchmark_quick_run_reports_every_target(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "record.py"), "--quick", "--dir", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    targets = [line for line in done.stdout.splitlines() if line.endswith(("PASS", "FAIL"))]
    assert sum(t.startswith("typed pub/sub ours/raw") for t in targets) == 3, done.stdout[-2000:]
    for payload in ("(100 B)", "(10 KB)", "(1 MB)"):
        assert any(payload in t for t in targets if t.startswith("typed pub/sub ours/raw")), done.stdout[-2000:]
    assert sum(t.startswith("recorder ours/bare") for t in targets) == 1, done.stdout[-2000:]
    assert sum(t.startswith("recorder messages lost") for t in targets) == 1, done.stdout[-2000:]
    assert sum(t.startswith("sustained drops + gaps") for t in targets) == 1, done.stdout[-2000:]
    assert sum(t.startswith("recorder RSS peak") for t in targets) == 1, done.stdout[-2000:]
    assert list(tmp_path.iterdir()) == [], "the scratch directory was not removed"
