"""What every benchmark does the same way: verdicts, package versions, and a scratch directory of its own."""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from collections.abc import Callable
from importlib import metadata as importlib_metadata
from pathlib import Path

from rich.console import Console


def pass_mark(ok: bool) -> str:
    """A coloured PASS/FAIL for rich output."""
    return "[green]PASS[/green]" if ok else "[red]FAIL[/red]"


def version(name: str, missing: str = "not installed") -> str:
    try:
        return importlib_metadata.version(name)
    except importlib_metadata.PackageNotFoundError:
        return missing


def scratch_parser(doc: str, quick: str) -> argparse.ArgumentParser:
    """The options every benchmark takes: ``--quick`` (what it does: ``quick``), ``--dir`` and ``--keep``."""
    parser = argparse.ArgumentParser(description=doc.split("\n\n", 1)[0])
    parser.add_argument("--quick", action="store_true", help=quick)
    parser.add_argument("--dir", type=Path, default=None, help="scratch directory (default: a temporary one)")
    parser.add_argument("--keep", action="store_true", help="keep the scratch directory")
    return parser


def proc_status(pid: int | str) -> dict[str, int]:
    """VmRSS and VmHWM (bytes) of a process (``"self"`` for this one), from /proc/PID/status."""
    out = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            out[key] = int(value.split()[0]) * 1024
    return out


def run_in_scratch(run: Callable[[Path, Console], None], prefix: str, parent: Path | None, keep: bool) -> int:
    """Call ``run(directory, console)`` in a new scratch directory, then remove it unless ``keep``; prints the total
    time and returns the exit code (0: a benchmark reports, whatever its results)."""
    if parent is not None:
        parent.mkdir(parents=True, exist_ok=True)
    # Our own subdirectory, even inside ``parent``, so that only what we wrote is removed.
    directory = Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
    console = Console(width=max(shutil.get_terminal_size((150, 24)).columns, 150))
    start = time.perf_counter()
    try:
        run(directory, console)
    finally:
        if keep:
            console.print(f"kept {directory}", highlight=False)
        else:
            shutil.rmtree(directory, ignore_errors=True)
    console.print(f"total {time.perf_counter() - start:.0f} s", highlight=False)
    return 0
