"""The benchmarks keep running: a quick pass of each checks it completes and reports every target.

Speed itself is judged by the benchmarks' printed ratios (`make bench`), not here.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_log_io_benchmark_quick_run_reports_every_target(tmp_path):
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "log_io.py"), "--quick", "--dir", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    targets = [line for line in done.stdout.splitlines() if line.endswith(("PASS", "FAIL"))]
    assert sum("writer ratio" in t for t in targets) == 6 and sum("reader ratio" in t for t in targets) == 6
    assert sum(t.startswith("latest_at p95") for t in targets) == 2


def test_view_benchmark_quick_run_reports_its_targets(tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "view.py"), "--quick", "--dir", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    targets = [line for line in done.stdout.splitlines() if line.endswith(("PASS", "FAIL"))]
    assert any(t.startswith("view work ours/rerun in one warm process") for t in targets)
    assert any(line.startswith("end to end, each its own process: ours/rerun") for line in done.stdout.splitlines())
    assert "view rrd verifies: PASS" in targets


def test_dataloader_benchmark_quick_run_reports_every_target(tmp_path):
    command = [sys.executable, str(ROOT / "benchmarks" / "dataloader.py"), "--quick", "--dir", str(tmp_path)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    targets = [line.rsplit(":", 1)[0] for line in done.stdout.splitlines() if line.endswith(("PASS", "FAIL"))]
    assert len(targets) == 6, done.stdout[-2000:]
    for what in ("low-dim samples/s", "image samples/s", "low-dim ours/naive", "image ours/naive", "peak RSS", "step"):
        assert any(what in t for t in targets), what


def test_loop_benchmark_quick_run_reports_every_target(tmp_path):
    command = [sys.executable, str(ROOT / "benchmarks" / "loop.py"), "--quick", "--dir", str(tmp_path)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=540)
    assert done.returncode == 0, done.stderr[-2000:]
    targets = [line for line in done.stdout.splitlines() if line.endswith(("PASS", "FAIL"))]
    assert len(targets) == 3, done.stdout[-2000:]
    assert any("lock-step over Zenoh vs in-process loop" in t for t in targets)
    assert any("BC-RNN round trip p99" in t for t in targets)
    assert "missed steps over Zenoh = 0: PASS" in targets, "a commander that answers every observation misses none"


def test_skills_benchmark_quick_run_builds_scikit_learns_trees_and_reports_its_target(tmp_path):
    command = [sys.executable, str(ROOT / "benchmarks" / "skills.py"), "--quick", "--dir", str(tmp_path)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    targets = [line for line in done.stdout.splitlines() if line.endswith(("PASS", "FAIL"))]
    assert any(t.startswith("agglomeration ours/scikit-learn") for t in targets)
    assert "the same trees as scikit-learn's: PASS" in targets


def test_imitate_benchmark_quick_run_times_each_stage_and_reports_its_target(tmp_path):
    command = [sys.executable, str(ROOT / "benchmarks" / "imitate.py"), "--quick", "--dir", str(tmp_path)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600, env={**os.environ, "MUJOCO_GL": "egl"})
    assert done.returncode == 0, done.stderr[-2000:]
    assert "track keypoints (Lucas-Kanade)" in done.stdout and "object graphs" in done.stdout
    targets = [line for line in done.stdout.splitlines() if line.endswith(("PASS", "FAIL"))]
    assert any(t.startswith("registration ours/open3d") for t in targets)
    assert "registration within 5 mm / 2 deg: PASS" in targets
