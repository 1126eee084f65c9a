"""The experiment scripts run end to end through the reel commands (tiny sizes: they check the plumbing)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from roboreel.replay.index import episodes_in

ROOT = Path(__file__).resolve().parents[1]


def test_the_image_experiment_records_trains_evaluates_and_writes_its_table(tmp_path):
    out = tmp_path / "bc_image.md"
    command = [
        sys.executable, str(ROOT / "experiments" / "bc_image.py"), "--demos", "2", "--steps", "2", "--seeds", "1",
        "--episodes", "1", "--max-steps", "10", "--image-size", "32", "--work", str(tmp_path / "work"),
        "--out", str(out), "--set", "optim.batch_size=4", "--set", "data.history=2", "--set", "data.val_fraction=0",
    ]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    demos = episodes_in(tmp_path / "work" / "pick_place_cube" / "demos")
    assert len(demos) == 2
    rollouts = list((tmp_path / "work" / "pick_place_cube").glob("bc_transformer-2/eval/pick_place_cube/seed-0/*.mcap"))
    assert len(rollouts) == 1
    table = out.read_text().splitlines()
    assert table[0].startswith("| task |") and table[2].startswith("| pick_place_cube | 2 | 2 |")

    run = tmp_path / "work" / "pick_place_cube" / "bc_transformer-2"
    trained = (run / "checkpoints" / "step-2" / "model.safetensors").stat().st_mtime_ns
    again = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-3000:]
    assert (run / "checkpoints" / "step-2" / "model.safetensors").stat().st_mtime_ns == trained, "the run is reused"
    assert len(episodes_in(tmp_path / "work" / "pick_place_cube" / "demos")) == 2, "so are the demos"
    changed = subprocess.run([*command, "--set", "optim.grad_clip=5.0"], capture_output=True, text=True, timeout=600)
    assert changed.returncode == 0, changed.stderr[-3000:]
    retrained = (run / "checkpoints" / "step-2" / "model.safetensors").stat().st_mtime_ns
    assert retrained != trained, "a run trained with other settings is not reused"
