"""Viewer benchmark: ``reel view`` against rerun's own ``rerun mcap convert`` of the same episode.

Run ``python benchmarks/view.py`` (about a minute) or ``python benchmarks/view.py --quick``
(a 10 s episode, used by a smoke test).

What is measured, and why
-------------------------
``reel view`` imports an episode with rerun's own MCAP importer (``rerun.chunk.McapReader``,
the one behind ``rerun mcap convert``) and adds what the importer cannot know (the robot
posed from its URDF, the TCP path, objects, metric depth, the series, a layout), so it cannot
be faster than the importer alone; what matters is how much it adds.
The episode: 60 s of a simulated Panda's streams (``roboreel.recorder.synthetic``: joint
states and TCP pose at 100 Hz; actions, simulator state, objects and task status at 20 Hz;
two 128x128 cameras at 20 Hz, each JPEG RGB + 16-bit depth + calibration, and their poses
on ``panda/tf``; pick_place_cube's MuJoCo model attached, so the view draws geometry: the world's own geoms
and the cube, the object the states pose). Each tool runs as its own process writing an .rrd file:
``reel view EPISODE -o ours.rrd`` and ``rerun mcap convert EPISODE -o theirs.rrd``. Reported:
wall time (best of ``repeats``, the two alternating), the process's peak resident memory
(``ru_maxrss`` from ``wait4``), the .rrd size, and whether ``rerun rrd verify`` accepts the
file.

The processes' times include starting them: rerun's is a native binary, ours a Python
interpreter that imports rerun, and that start-up alone is most of the gap between the two.
So the target is judged on the same two jobs inside one warm Python process, after every
import: rerun's importer writing the .rrd (``McapReader(...).stream().write_rrd``) against
``reel view``'s work (``log_episodes``, the layout, the flush), which is what roboreel adds to
rerun's importer. Target: that ratio ours/rerun <= 1.5. The end-to-end ratio of the two
processes is printed beside it, without a verdict.

The exit code is 0 whatever the results (this is a report) unless a tool fails.
"""

from __future__ import annotations

import functools
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from report import pass_mark, run_in_scratch, scratch_parser, version
from rich.console import Console
from rich.table import Table

from roboreel.control.env import PandaEnv
from roboreel.control.tasks.registry import get_task
from roboreel.recorder.synthetic import SyntheticSpec, write_synthetic_episode
from roboreel.replay.episode_reader import EpisodeReader

#: ``reel view``'s work against rerun's importer alone, both in one warm process.
TARGET = 1.5
RERUN = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
REEL = [sys.executable, "-m", "roboreel.cli.main"]


@dataclass(frozen=True)
class Sizes:
    seconds: float
    repeats: int


FULL = Sizes(seconds=60.0, repeats=5)
QUICK = Sizes(seconds=10.0, repeats=1)


@dataclass
class Run:
    seconds: float = float("inf")
    peak_rss: int = 0  # bytes
    rrd_bytes: int = 0
    verified: bool = False


def run_tool(command: list[str], rrd: Path) -> Run:
    """Run ``command`` as a child process; its wall time and peak memory, and the .rrd it wrote."""
    start = time.perf_counter()
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(child.pid, 0)
    seconds = time.perf_counter() - start
    stderr = child.stderr.read().decode(errors="replace") if child.stderr else ""
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        raise SystemExit(f"error: {' '.join(command)} failed ({child.returncode}): {stderr[-2000:]}")
    verify = subprocess.run([RERUN, "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=600)
    return Run(seconds, usage.ru_maxrss * 1024, rrd.stat().st_size, verify.returncode == 0)


IN_PROCESS = """
import json, sys, time
from pathlib import Path
import rerun as rr
from rerun.chunk import McapReader
from roboreel.replay.view.blueprint import default_blueprint
from roboreel.replay.view.viewer import log_episodes
episode, directory, repeats = sys.argv[1], sys.argv[2], int(sys.argv[3])
best = {"ours": float("inf"), "theirs": float("inf")}
for rep in range(repeats):
    for who in ("ours", "theirs") if rep % 2 == 0 else ("theirs", "ours"):
        start = time.perf_counter()
        if who == "theirs":
            McapReader(episode).stream().write_rrd(f"{directory}/theirs-warm.rrd", application_id="bench",
                                                   recording_id=f"theirs-{rep}")
        else:
            rec = rr.RecordingStream("bench", recording_id=f"ours-{rep}")
            rec.save(f"{directory}/ours-warm.rrd")
            rec.send_blueprint(default_blueprint(log_episodes(rec, [Path(episode)])))
            rec.flush()
            rec.disconnect()
        best[who] = min(best[who], time.perf_counter() - start)
print(json.dumps(best))
"""


def in_process(episode: Path, directory: Path, repeats: int) -> dict[str, float]:
    """Best times of the two jobs inside one Python process that has already imported everything."""
    command = [sys.executable, "-c", IN_PROCESS, str(episode), str(directory), str(repeats)]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"error: the in-process run failed: {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _import_seconds() -> float:
    """How long a Python process takes to start and import what ``reel view`` needs, before it does anything."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import roboreel.cli.view_cmd"], check=True)
    return time.perf_counter() - start


def run(sizes: Sizes, directory: Path, console: Console) -> None:
    console.print(
        f"python {platform.python_version()}, rerun-sdk {version('rerun-sdk')}, mcap {version('mcap')}, "
        f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}",
        highlight=False,
    )
    spec = SyntheticSpec(duration_s=sizes.seconds, image_size=128, camera_hz=20.0, cameras=("agentview", "eye_in_hand"))
    start = time.perf_counter()
    # pick_place_cube's scene: the view draws geometry from it (the world's geoms, the cube posed by the states)
    model = PandaEnv(get_task("pick_place_cube")).scene.xml
    episode = write_synthetic_episode(
        directory, "view-bench", spec, start_ns=1_700_000_000_000_000_000, model_xml=model
    )
    with EpisodeReader(episode) as reader:
        messages = reader.message_count
    console.print(
        f"episode: {sizes.seconds:g} s, {messages:,} messages, {episode.stat().st_size / 1e6:.1f} MB, two 128x128 "
        f"cameras at 20 Hz; written in {time.perf_counter() - start:.1f} s",
        highlight=False,
    )
    ours, theirs = Run(), Run()
    commands = {
        "ours": [*REEL, "view", str(episode), "-o", str(directory / "ours.rrd")],
        "theirs": [RERUN, "mcap", "convert", str(episode), "-o", str(directory / "theirs.rrd")],
    }
    for rep in range(sizes.repeats):
        for who in ("ours", "theirs") if rep % 2 == 0 else ("theirs", "ours"):
            result = run_tool(commands[who], directory / f"{who}.rrd")
            best = ours if who == "ours" else theirs
            if result.seconds < best.seconds:
                best.__dict__.update(result.__dict__)
    ratio = ours.seconds / theirs.seconds
    imports = min(_import_seconds() for _ in range(sizes.repeats))
    warm = in_process(episode, directory, sizes.repeats)
    work = warm["ours"] / warm["theirs"]
    table = Table(title=f"reel view vs rerun mcap convert, best of {sizes.repeats}", title_justify="left")
    for name in ("tool", "seconds", "peak RSS MB", ".rrd MB", "rrd verify", "ours/rerun"):
        table.add_column(name, justify="left" if name == "tool" else "right")
    for name, result, shown in (("ours: reel view -o", ours, f"{ratio:.2f}"),
                                ("rerun mcap convert -o", theirs, "")):  # fmt: skip
        table.add_row(name, f"{result.seconds:.2f}", f"{result.peak_rss / 1e6:,.0f}", f"{result.rrd_bytes / 1e6:.1f}",
                      "ok" if result.verified else "FAILED", shown)  # fmt: skip
    console.print(table)
    console.print(
        f"Times include each process's start: for ours, Python importing rerun and roboreel takes {imports:.2f} s "
        f"of it (rerun's is a native binary). Memory: ours/rerun {ours.peak_rss / theirs.peak_rss:.2f}.",
        highlight=False,
    )
    console.print(
        f"In one warm Python process (no start, no imports): reel view's work {warm['ours']:.2f} s, rerun's importer "
        f"writing the .rrd {warm['theirs']:.2f} s: ours/rerun {work:.2f}.",
        highlight=False,
    )
    console.print("\n[bold]Targets[/bold]")
    console.print(
        f"view work ours/rerun in one warm process {work:.2f} <= {TARGET:g}: {pass_mark(work <= TARGET)}",
        highlight=False,
    )
    console.print(f"end to end, each its own process: ours/rerun {ratio:.2f} (no target: Python's start-up)")
    console.print(f"view rrd verifies: {pass_mark(ours.verified)}", highlight=False)


def main(argv: list[str] | None = None) -> int:
    parser = scratch_parser(__doc__, "a 10 s episode, one run each (< 30 s)")
    args = parser.parse_args(argv)
    return run_in_scratch(functools.partial(run, QUICK if args.quick else FULL), "roboreel-view-", args.dir, args.keep)


if __name__ == "__main__":
    sys.exit(main())
