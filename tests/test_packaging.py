"""The wheel carries every module of the source tree (ARCHITECTURE.md section 1)."""

from __future__ import annotations

import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_contains_every_module(tmp_path):
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp_path),
            str(ROOT),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    (wheel,) = tmp_path.glob("roboreel-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    package_dir = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    expected = set()
    for package, folder in package_dir.items():
        for path in (ROOT / folder).rglob("*"):
            if path.suffix in {".py", ".proto", ".pyi"} and "__pycache__" not in path.parts:
                inside = path.relative_to(ROOT / folder).as_posix()
                expected.add(f"{package.replace('.', '/')}/{inside}")
    missing = sorted(expected - names)
    assert not missing, f"not in the wheel: {missing}"
    assert "roboreel/schemas/proto/roboreel/action_pb2.py" in names
    entry_points = next(n for n in names if n.endswith("entry_points.txt"))
    assert "reel = roboreel.cli.main:main" in zipfile.ZipFile(wheel).read(entry_points).decode()


def test_every_subpackage_is_declared():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    declared = set(config["packages"])
    for package, folder in config["package-dir"].items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder).parts
            assert ".".join((package, *rel)) in declared, f"{init.parent} is not in [tool.setuptools] packages"
