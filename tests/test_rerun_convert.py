"""Episodes stay Foxglove-typed, so rerun's own MCAP importer turns their cameras into rerun images."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from roboreel.recorder.synthetic import SyntheticSpec, write_synthetic_episode
from tests.conftest import T0

RERUN = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))


def _rrd_print(rrd: Path) -> str:
    done = subprocess.run([RERUN, "rrd", "print", "-v", str(rrd)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


@pytest.mark.parametrize(
    ("jpeg", "topic", "component"),
    [
        (True, "/panda/cameras/agentview/rgb/compressed", "EncodedImage:blob"),
        (False, "/panda/cameras/agentview/rgb", "Image:buffer"),
    ],
)
def test_rerun_mcap_convert_yields_image_entities(tmp_path, jpeg, topic, component):
    spec = SyntheticSpec(duration_s=1.0, image_size=32, camera_hz=10, jpeg=jpeg)
    episode = write_synthetic_episode(tmp_path, "cam", spec, start_ns=T0)
    rrd = tmp_path / "cam.rrd"
    done = subprocess.run(
        [RERUN, "mcap", "convert", str(episode), "-o", str(rrd)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    verify = subprocess.run([RERUN, "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr
    printed = _rrd_print(rrd)
    rows = [
        int(m.group(1))
        for m in re.finditer(
            rf"with (\d+) rows .* - {re.escape(topic)} - data columns: "
            rf"\[[^\]]*{re.escape(topic)}@{re.escape(component)}",
            printed,
        )
    ]
    assert sum(rows) == 10, f"expected 10 frames as {component} on {topic}"
    depth = re.search(r"- /panda/cameras/agentview/depth - data columns: \[[^\]]*Image:buffer", printed)
    assert depth, "depth (16UC1 RawImage) becomes a rerun Image too"
