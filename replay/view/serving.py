"""A web viewer served from here, bound to loopback unless asked otherwise (``reel view --serve``).

roboreel listens on loopback only by default (ARCHITECTURE.md section 6), and ``--serve`` is
meant for SSH port forwarding. The rerun SDK's ``serve_grpc`` and ``serve_web_viewer`` take no
bind address and listen on every interface, so the server is rerun's own CLI (``rerun
--serve-web --bind ADDR``: the web viewer and the gRPC proxy it feeds) run as a child process,
and the recording is sent to it with ``connect_grpc``.
"""

from __future__ import annotations

import re
import socket
import subprocess
import tempfile
import time
from pathlib import Path
from urllib.parse import quote

import rerun_cli

from roboreel.schemas.errors import RoboreelError

LOOPBACK = "127.0.0.1"
GRPC_PORT = 9876  # rerun's defaults
WEB_PORT = 9090
#: How long the server may take to listen.
START_TIMEOUT_S = 20.0


class ServeError(RoboreelError):
    """rerun's server could not be started; the message says why and what to change."""


def rerun_binary() -> str:
    """rerun's own executable, in the SDK's wheel (``rerun_cli``). Not the ``rerun`` script in the virtualenv: that
    is a Python wrapper running the executable as its child, which a stopped wrapper leaves behind, serving."""
    binary = Path(rerun_cli.__file__).with_name("rerun")
    if not binary.exists():
        raise ServeError(f"rerun's executable is missing ({binary}); reinstall rerun-sdk")
    return str(binary)


def _reachable(bind: str) -> str:
    """The address to connect to a server bound to ``bind`` (an unspecified address is reached on loopback)."""
    return {"0.0.0.0": LOOPBACK, "::": "::1", "": LOOPBACK}.get(bind, bind)


class ServedViewer:
    """rerun's web viewer and gRPC proxy on ``bind``, as a child process, from ``start`` until ``close``."""

    def __init__(self, bind: str = LOOPBACK, grpc_port: int = GRPC_PORT, web_port: int = WEB_PORT) -> None:
        self.bind, self.grpc_port, self.web_port = bind, grpc_port, web_port
        self._proc: subprocess.Popen | None = None
        self._log = tempfile.TemporaryFile()  # noqa: SIM115 (open while the server runs; closed by close())

    @property
    def grpc_url(self) -> str:
        host = _reachable(self.bind)
        host = f"[{host}]" if ":" in host else host
        return f"rerun+http://{host}:{self.grpc_port}/proxy"

    @property
    def web_url(self) -> str:
        host = _reachable(self.bind)
        host = f"[{host}]" if ":" in host else host
        return f"http://{host}:{self.web_port}/?url={quote(self.grpc_url, safe='')}"

    def start(self) -> None:
        """Start the server and wait until both its ports accept connections."""
        command = [rerun_binary(), "--serve-web", "--bind", self.bind, "--port", str(self.grpc_port)]
        command += ["--web-viewer-port", str(self.web_port)]
        self._proc = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + START_TIMEOUT_S
        waiting = [self.grpc_port, self.web_port]
        while waiting:
            if self._proc.poll() is not None or time.monotonic() > deadline:
                why = self._output() or "it did not listen in time"
                self.close()
                raise ServeError(
                    f"rerun could not serve on {self.bind} ports {self.grpc_port} (gRPC) and {self.web_port} (web): "
                    f"{why}; choose free ports with --grpc-port and --web-port"
                )
            try:
                socket.create_connection((_reachable(self.bind), waiting[0]), timeout=0.5).close()
                waiting.pop(0)
            except OSError:
                time.sleep(0.05)

    def _output(self) -> str:
        self._log.seek(0)
        text = re.sub(r"\x1b\[[0-9;]*m", "", self._log.read().decode(errors="replace"))  # its colours
        lines = [line for line in text.splitlines() if line.strip()]
        return lines[-1].strip() if lines else ""

    def close(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            self._proc.terminate()
            try:
                self._proc.wait(10)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        self._log.close()
