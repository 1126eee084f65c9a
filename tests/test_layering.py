"""The layering of ARCHITECTURE.md at run time: reading, indexing and viewing episodes work on a machine without
MuJoCo, PLACO or torch (someone inspecting logs on a laptop needs none of them). `make lint` checks the same on
the import graph (pyproject.toml, [tool.importlinter]); this catches what a graph cannot see, e.g. an import
made by name at run time."""

from __future__ import annotations

import subprocess
import sys

#: Run with the heavy libraries made unimportable: ``sys.modules[name] = None`` makes ``import name`` fail.
WITHOUT_HEAVY_LIBRARIES = """
import importlib, pkgutil, sys

HEAVY = ("mujoco", "placo", "torch")
for name in HEAVY:
    sys.modules[name] = None

import roboreel.replay.view
for module in [
    "roboreel.replay.episode_reader", "roboreel.replay.frames", "roboreel.replay.check", "roboreel.replay.recover",
    "roboreel.replay.index", "roboreel.cli.log_cmd", "roboreel.cli.ls_cmd", "roboreel.cli.view_cmd",
    *(m.name for m in pkgutil.walk_packages(roboreel.replay.view.__path__, "roboreel.replay.view.")),
]:
    importlib.import_module(module)

from roboreel.cli.main import main

directory, episode, rrd = sys.argv[1:]
assert main(["ls", directory]) == 0
assert main(["log", "info", episode]) == 0
assert main(["log", "check", episode]) == 0
assert main(["view", episode, "-o", rrd]) == 0
assert all(sys.modules[name] is None for name in HEAVY), "nothing got around the block"
print("LIGHT OK")
"""


def test_reading_indexing_and_viewing_import_no_mujoco_placo_or_torch(synthetic_dir, tmp_path):
    episode = synthetic_dir / "ep-0.mcap"
    rrd = tmp_path / "ep-0.rrd"
    done = subprocess.run(
        [sys.executable, "-c", WITHOUT_HEAVY_LIBRARIES, str(synthetic_dir), str(episode), str(rrd)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "LIGHT OK" in done.stdout and "ep-0" in done.stdout
    assert rrd.stat().st_size > 0


def test_the_blocking_itself_works():
    """The check above would pass vacuously if blocking a module did not make importing it fail."""
    script = "import sys; sys.modules['mujoco'] = None; import roboreel.control.env"
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode != 0 and "mujoco" in done.stderr
