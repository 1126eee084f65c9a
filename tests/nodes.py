"""Nodes as their own processes, for tests: `reel router`, `reel robot`, ... started with this interpreter."""

from __future__ import annotations

import contextlib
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


def free_endpoint() -> str:
    """A loopback endpoint nobody listens on yet."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{sock.getsockname()[1]}"


@contextmanager
def live_robot(task: str = "pick_place_cube", **config) -> Iterator[tuple]:
    """A robot node stepping in this process, on a session listening on an endpoint of its own (for clients that
    connect with plain Zenoh), once it answers its services: (node, session, endpoint, thread)."""
    import threading

    from roboreel.control.robot_node import RobotNode, RobotNodeConfig
    from roboreel.schemas.transport import call, open_session

    endpoint = free_endpoint()
    session = open_session(listen=[endpoint])
    robot = RobotNode(session, RobotNodeConfig(task=task, **config))
    stop = threading.Event()

    def serve() -> None:
        with contextlib.suppress(Exception):  # a loop that dies keeps its reason in robot.failure, for the test
            robot.run(stop)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        call(session, f"{robot.prefix}/service/info", b"{}", timeout=120)
        yield robot, session, endpoint, thread
    finally:
        stop.set()
        thread.join(10)
        robot.close()
        session.close()


def wait_until(condition, timeout: float = 30.0, what: str = "the condition") -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.002)
