"""Screenshot of what ``reel view`` shows a person: ``python scripts/screenshot_view.py EPISODE OUT.png``.

The structural checks of a view (``rrd verify``, the entity tests) pass on views that a person finds unreadable, so
a change to the view is looked at, in the web viewer a newcomer would open. This serves the episode with
``reel view EPISODE --serve`` and captures rerun's web viewer in headless Chromium, driven over the DevTools
protocol (``websockets``), once the viewer has loaded the data.

Chromium runs without a GPU: the viewer renders through WebGL (``renderer=webgl``) on SwiftShader, Chromium's CPU
rasterizer, which must be allowed explicitly (``--use-angle=swiftshader --enable-unsafe-swiftshader``). Chromium's
own ``--screenshot`` fires while the viewer is still loading, so this waits instead until the canvas is up and
repeated captures stop changing: while data streams in, the viewer redraws (and shows its latency); once all of it
is in, it stands still. On two busy cores that takes one to two minutes.

Needs Debian's ``chromium`` (``apt-get install -y chromium``); nothing in ``make test`` does.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

REEL = [sys.executable, "-m", "roboreel.cli.main"]
CHROMIUM_NAMES = ("chromium", "chromium-browser")
#: What makes rerun's WebGL viewer render in headless Chromium on a machine without a GPU.
CHROMIUM_FLAGS = (
    "--headless=new",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
    "--hide-scrollbars",
    "--mute-audio",
    "--no-first-run",
    "--no-default-browser-check",
)
#: Seconds between captures, and how many equal captures in a row mean the viewer has everything.
CAPTURE_EVERY_S = 4.0
SETTLED_CAPTURES = 3


class ScreenshotError(Exception):
    """Why no screenshot was taken, in one line that names the fix."""


@dataclass(frozen=True)
class Served:
    """How ``reel view --serve`` is started and where its two servers listen."""

    command: list[str]
    web_port: int
    grpc_port: int

    @property
    def viewer_url(self) -> str:
        data = urllib.parse.quote(f"rerun+http://127.0.0.1:{self.grpc_port}/proxy", safe="")
        return f"http://127.0.0.1:{self.web_port}/?url={data}&renderer=webgl"


def serve_command(episode: Path) -> Served:
    """``reel view --serve`` on loopback, on two free ports: a view served by someone else is never photographed,
    and nothing is opened to the network."""
    web_port, grpc_port = _free_port(), _free_port()
    command = [*REEL, "view", str(episode), "--serve", "--bind", "127.0.0.1", "--web-port", str(web_port),
               "--grpc-port", str(grpc_port)]  # fmt: skip
    return Served(command, web_port=web_port, grpc_port=grpc_port)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _check_port_free(port: int, what: str) -> None:
    """A server already on the port would be screenshotted in place of this episode's."""
    with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), timeout=1):
        raise ScreenshotError(
            f"port {port} ({what}) is in use, probably by another `reel view --serve` or `rerun --serve-web`: "
            "stop it and run this again"
        )


def find_chromium() -> str:
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    raise ScreenshotError("chromium is not installed (not on PATH): install it with `apt-get install -y chromium`")


@contextlib.contextmanager
def serving(served: Served, log: Path, timeout_s: float) -> Iterator[None]:
    """``reel view --serve`` running, once it says it serves (all of the episode logged); stopped on exit."""
    for port, what in ((served.web_port, "rerun's web viewer"), (served.grpc_port, "rerun's gRPC server")):
        _check_port_free(port, what)
    with log.open("w") as out:
        env = {**os.environ, "PYTHONUNBUFFERED": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
        env["COLUMNS"] = "1000"  # rich wraps at 80 columns in a pipe; its error must stay one line to be quoted
        proc = subprocess.Popen(served.command, stdout=out, stderr=subprocess.STDOUT, env=env)
    try:
        deadline = time.monotonic() + timeout_s
        while "serving the web viewer" not in log.read_text():
            if proc.poll() is not None:
                last = log.read_text().strip().splitlines()[-1:] or ["(no output)"]
                raise ScreenshotError(f"`reel view --serve` exited with {proc.returncode}: {last[0]}")
            if time.monotonic() > deadline:
                raise ScreenshotError(f"`reel view --serve` was not serving after {timeout_s:.0f} s: raise --wait")
            time.sleep(0.2)
        yield
    finally:
        _stop(proc)


@contextlib.contextmanager
def chromium(executable: str, width: int, height: int, profile: Path) -> Iterator[str]:
    """Headless Chromium with an empty page; the DevTools websocket URL of that page."""
    args = [executable, *CHROMIUM_FLAGS, "--remote-debugging-port=0", f"--user-data-dir={profile}"]
    args += [f"--window-size={width},{height}", *(["--no-sandbox"] if os.geteuid() == 0 else []), "about:blank"]
    log = profile.parent / "chromium.log"
    with log.open("w") as out:
        proc = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        active = profile / "DevToolsActivePort"  # Chromium writes its port here once DevTools listens
        deadline = time.monotonic() + 60
        while not active.exists() or len(active.read_text().split()) < 2:
            if proc.poll() is not None or time.monotonic() > deadline:
                last = log.read_text().strip().splitlines()[-1:] or ["(no output)"]
                raise ScreenshotError(f"chromium did not start its DevTools server: {last[0]}")
            time.sleep(0.1)
        port = active.read_text().split()[0]
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as response:
            pages = [t for t in json.load(response) if t["type"] == "page"]
        yield pages[0]["webSocketDebuggerUrl"]
    finally:
        _stop(proc, group=True)


def _stop(proc: subprocess.Popen, group: bool = False) -> None:
    """SIGTERM (``reel view --serve`` stops serving cleanly on it), then SIGKILL after 10 s."""
    if proc.poll() is not None:
        return
    send = (lambda sig: os.killpg(proc.pid, sig)) if group else proc.send_signal
    send(signal.SIGTERM)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        send(signal.SIGKILL)
        proc.wait()


class DevTools:
    """A DevTools protocol connection to one page: commands answered in order, events ignored."""

    def __init__(self, websocket) -> None:
        self._ws = websocket
        self._next_id = 0

    async def call(self, method: str, **params) -> dict:
        self._next_id += 1
        await self._ws.send(json.dumps({"id": self._next_id, "method": method, "params": params}))
        while True:
            reply = json.loads(await self._ws.recv())
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise ScreenshotError(f"chromium refused {method}: {reply['error'].get('message')}")
                return reply["result"]

    async def evaluate(self, expression: str):
        return (await self.call("Runtime.evaluate", expression=expression, returnByValue=True))["result"].get("value")


#: The viewer's page shows its canvas once the app runs, and its centre text when it cannot (crash, no WebGL).
_PAGE_STATE = """(() => {
  const canvas = document.getElementById("the_canvas_id");
  const text = document.getElementById("center_text");
  return {
    running: !!canvas && canvas.classList.contains("visible"),
    message: text && text.classList.contains("visible") ? text.innerText.trim() : "",
  };
})()"""


async def capture(page_ws: str, url: str, width: int, height: int, wait_s: float) -> tuple[bytes, bool]:
    """The PNG of the viewer once it stands still (or at ``wait_s``), and whether it had settled."""
    import websockets

    async with websockets.connect(page_ws, max_size=None) as ws:
        page = DevTools(ws)
        await page.call("Page.enable")
        await page.call(
            "Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1, mobile=False
        )
        await page.call("Page.navigate", url=url)
        deadline = time.monotonic() + wait_s
        last, same = b"", 0
        while time.monotonic() < deadline:
            await asyncio.sleep(CAPTURE_EVERY_S)
            state = await page.evaluate(_PAGE_STATE) or {}
            if "crashed" in state.get("message", "").lower() or "error" in state.get("message", "").lower():
                raise ScreenshotError(f"rerun's web viewer failed in chromium: {' '.join(state['message'].split())}")
            if not state.get("running"):
                continue  # still loading the viewer's own bundle
            png = base64.b64decode((await page.call("Page.captureScreenshot", format="png"))["data"])
            same = same + 1 if png == last else 1
            last = png
            if same >= SETTLED_CAPTURES:
                return png, True
        return last, False


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("episode", type=Path, metavar="EPISODE", help="episode file (.mcap)")
    parser.add_argument("out", type=Path, metavar="OUT.png", help="the PNG to write")
    parser.add_argument("--width", type=int, default=1600, help="viewport width in pixels (default 1600)")
    parser.add_argument("--height", type=int, default=1000, help="viewport height in pixels (default 1000)")
    parser.add_argument(
        "--wait", type=float, default=300.0, help="seconds to wait for the view to be served and to load (default 300)"
    )
    args = parser.parse_args(argv)
    try:
        if not args.episode.is_file():
            raise ScreenshotError(f"{args.episode}: no such episode file")
        try:
            import websockets  # noqa: F401 - checked before anything starts
        except ImportError as exc:
            raise ScreenshotError("the `websockets` package is missing: `pip install websockets`") from exc
        executable = find_chromium()
        served = serve_command(args.episode)
        with tempfile.TemporaryDirectory(prefix="screenshot_view-") as tmp:
            work = Path(tmp)
            started = time.monotonic()
            with (
                serving(served, work / "reel_view.log", args.wait),
                chromium(executable, args.width, args.height, work / "profile") as page_ws,
            ):
                left = args.wait - (time.monotonic() - started)
                png, settled = asyncio.run(capture(page_ws, served.viewer_url, args.width, args.height, left))
        if not png:
            raise ScreenshotError(f"the viewer never came up within --wait {args.wait:.0f} s: raise --wait")
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_bytes(png)
    except ScreenshotError as exc:
        print(f"screenshot_view: error: {exc}", file=sys.stderr)
        return 2
    if not settled:
        print(
            f"screenshot_view: wrote {args.out}, but the viewer was still changing after --wait {args.wait:.0f} s: "
            "it may not show all of the episode; raise --wait",
            file=sys.stderr,
        )
        return 1
    print(f"wrote {args.out} ({args.width}x{args.height}, {time.monotonic() - started:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
