"""The README's Python examples run as written, on the data `make demo` leaves behind, so none can go stale.

Every ```python block of README.md runs in a subprocess of its own, its working directory laid out as after
`make demo` (the demo's data directory, taken from the Makefile, holding one small recorded demonstration in place
of the demo's fifty). A block that talks to `reel router` gets a real router: the only change made to a block's
text is the router's default endpoint, swapped for that router's own port so parallel test runs never collide.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from roboreel.replay.index import episodes_in
from roboreel.schemas.messages import Action
from roboreel.schemas.transport import DEFAULT_ROUTER, open_session
from tests.nodes import REEL, running_router

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
BLOCK_TIMEOUT_S = 180


@dataclass(frozen=True)
class Block:
    """One ```python block: where it starts (1-based line of its first code line), the section it is in, its code."""

    line: int
    section: str
    code: str

    @property
    def name(self) -> str:
        return f"README.md:{self.line} ({self.section})"


def readme_blocks(text: str) -> list[Block]:
    """Every ```python block of a Markdown text, with the heading it sits under."""
    blocks, section, code, start = [], "top", None, 0
    for number, line in enumerate(text.splitlines(), 1):
        if code is not None:
            if line.strip() == "```":
                blocks.append(Block(start, section, "\n".join(code) + "\n"))
                code = None
            else:
                code.append(line)
        elif line.startswith("#"):
            section = line.lstrip("#").strip()
        elif line.strip() == "```python":
            code, start = [], number + 1
    assert code is None, f"README.md: the ```python block at line {start} is never closed"
    return blocks


def run_block(block: Block, cwd: Path, replace: dict[str, str] | None = None) -> str:
    """Run one block with this interpreter in ``cwd``; its stdout, or a test failure naming the block and its error."""
    code = block.code
    for old, new in (replace or {}).items():
        code = code.replace(old, new)
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "PYTHONUNBUFFERED": "1"}
    try:
        done = subprocess.run(
            [sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True, timeout=BLOCK_TIMEOUT_S
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"{block.name} did not finish within {BLOCK_TIMEOUT_S} s", pytrace=False)
    if done.returncode != 0:
        error = done.stderr.strip().splitlines()
        pytest.fail(
            f"{block.name} failed (exit {done.returncode}): {error[-1] if error else '(no output)'}\n"
            + "\n".join(error[-25:]),
            pytrace=False,
        )
    return done.stdout


BLOCKS = readme_blocks(README.read_text())


def _demo_episodes_dir() -> Path:
    """Where `make demo` records its demonstrations, relative to the repository: read from the Makefile's demo
    target, so this test's layout follows the Makefile if it changes."""
    makefile = (ROOT / "Makefile").read_text()
    demo_dir = re.search(r"^DEMO_DIR\s*\?=\s*(\S+)", makefile, re.M)
    record = re.search(r"reel record .*?--out (\S+)", makefile, re.S)
    assert demo_dir and record, "Makefile: no DEMO_DIR or no `reel record ... --out DIR` in the demo target"
    return Path(record.group(1).replace("$(DEMO_DIR)", demo_dir.group(1)))


@pytest.fixture(scope="module")
def after_demo(tmp_path_factory) -> Path:
    """A directory laid out as after `make demo`: one scripted pick_place_cube demonstration where it puts fifty."""
    root = tmp_path_factory.mktemp("after_demo")
    episodes = root / _demo_episodes_dir()
    subprocess.run(
        [*REEL, "record", "--task", "pick_place_cube", "--device", "scripted", "--episodes", "1", "--out", episodes],
        check=True,
        capture_output=True,
        timeout=300,
        env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")},
    )
    assert len(episodes_in(episodes)) == 1
    return root


def test_the_readme_has_its_examples():
    sections = {block.section for block in BLOCKS}
    assert {"Driving the simulated Panda from Python", "Reading an episode from Python"} <= sections, sections


@pytest.mark.parametrize("block", [b for b in BLOCKS if DEFAULT_ROUTER not in b.code], ids=lambda b: b.name)
def test_readme_block_runs(block, after_demo):
    run_block(block, after_demo)


@pytest.mark.parametrize("block", [b for b in BLOCKS if DEFAULT_ROUTER in b.code], ids=lambda b: b.name)
def test_readme_zenoh_block_reaches_the_router(block, after_demo, tmp_path):
    """The block's commands arrive at a real `reel router`, where a robot node would take them."""
    with running_router(tmp_path) as endpoint:
        session = open_session(connect=[endpoint], mode="client", connect_timeout=10)
        received: list[bytes] = []
        lock = threading.Lock()

        def on_sample(sample) -> None:
            with lock:
                received.append(bytes(sample.payload))

        subscriber = session.declare_subscriber("panda/command", on_sample)
        try:
            run_block(block, after_demo, {DEFAULT_ROUTER: endpoint})
            deadline = time.monotonic() + 5
            while not received and time.monotonic() < deadline:
                time.sleep(0.05)
        finally:
            subscriber.undeclare()
            session.close()
    assert len(received) == 20, f"{block.name} ran, but {len(received)} of its 20 commands reached the router"
    assert {Action.FromString(payload).source for payload in received} == {"my-client"}


def test_a_failing_block_is_named_with_its_error(tmp_path):
    bad = Block(7, "An example", "import json\njson.loads('{')\n")
    with pytest.raises(pytest.fail.Exception) as failure:
        run_block(bad, tmp_path)
    first_line = str(failure.value).splitlines()[0]
    assert first_line.startswith("README.md:7 (An example) failed (exit 1): json.decoder.JSONDecodeError"), first_line
