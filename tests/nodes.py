"""Nodes as their own processes, for tests: `reel router`, `reel robot`, ... started with this interpreter."""

from __future__ import annotations

import itertools
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

REEL = [sys.executable, "-m", "roboreel.cli.main"]
_PORTS = itertools.count(17600 + 100 * (os.getpid() % 50))


def spawn(*args: str, log: Path) -> subprocess.Popen:
    """``reel ARGS`` in a process of its own, its output in ``log``."""
    return subprocess.Popen(
        [*REEL, *args], stdout=log.open("w"), stderr=subprocess.STDOUT, env={**os.environ, "PYTHONUNBUFFERED": "1"}
    )


@contextmanager
def running_router(tmp_path: Path) -> Iterator[str]:
    """A `reel router` on a port of its own, once it accepts connections; its endpoint."""
    endpoint = f"tcp/127.0.0.1:{next(_PORTS)}"
    proc = spawn("router", "--listen", endpoint, log=tmp_path / "router.log")
    port = int(endpoint.rsplit(":", 1)[1])
    deadline = time.monotonic() + 30
    try:
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < deadline, (tmp_path / "router.log").read_text()
                time.sleep(0.1)
        yield endpoint
    finally:
        proc.terminate()
        proc.wait(10)
