"""Recording benchmark: our typed Zenoh transport and recorder against raw Zenoh and the bare ``mcap`` writer.

Run ``python benchmarks/record.py`` (about 7 minutes: the sustained recording lasts 5) or
``python benchmarks/record.py --quick`` (under a minute, used by a smoke test);
``--minutes M`` sets the length of the sustained recording.

What is measured, and why
-------------------------
Every node talks through ``roboreel.schemas.transport`` and every demonstration goes through
``RecorderNode`` into an ``EpisodeWriter``, so neither may cost much over the libraries
underneath, and a recording may lose nothing. These machines are small and shared, so each
speed is a ratio *against a baseline measured in the same run*:

1. Typed pub/sub against raw Zenoh, for 100 B, 10 KB and 1 MB payloads: messages/s delivered
   to a subscriber in a second session of this process (two peers on loopback, the second
   connected to the first). Ours: ``Publisher(session, "benchN/cameras/cam/rgb", block=True)``
   ``.put(msg)`` of a ``foxglove.RawImage`` (the registry's type for ``*/cameras/*/rgb``) whose
   serialized size is the payload size, so serializing, the 24-byte attachment and, on the
   other side, ``Subscriber(..., decode=True)`` (Zenoh's ring channel, its own thread, type
   check, sequence tracking and ``FromString``: what every node pays) are all included. Raw:
   ``session.declare_publisher(key, congestion_control=BLOCK).put(bytes)`` of the same
   serialized bytes, received by a plain ``declare_subscriber`` callback that takes the
   sample's bytes (``payload.to_bytes()``) and counts: the least a subscriber does to use a
   sample, and the baseline of the targets. A second raw row, whose callback only counts and
   never reads the payload, is printed beside it (for 1 MB, reading the bytes is a 1 MB copy,
   which ZBytes' lack of a buffer protocol makes unavoidable for any Python subscriber). Both
   publishers block (``CongestionControl.BLOCK``), so Zenoh drops nothing; what our subscriber
   queue could not hold is reported as dropped (the queue holds at most 256 MB of samples).
   The publisher puts for a fixed time; the rate is messages delivered / (last delivery - first
   put). Best of ``repeats``, ours and the raw ones alternating. Targets: ours/raw >= 0.25 (100 B),
   >= 0.5 (10 KB and 1 MB).
2. The recorder end to end against the bare MCAP writer on the same messages: a burst of
   joint states at 500 Hz and two JPEG cameras at 30 Hz (640x480, ``cv2`` quality 90, simulated
   time, published as fast as possible with blocking publishers and ``put_serialized`` of
   bytes serialized beforehand). The recorder runs in a process of its own (this script with
   ``--recorder-child``: a session connected to this one, a ``RecorderNode`` on ``bench/**``,
   episodes started and finished on request over a pipe). Ours: time from the first put to the
   episode closed (``RecorderNode.finish``: written, fsynced, renamed), after the recorder has
   received as many samples as were published. Bare: ``mcap.writer.Writer`` (zstd, 1 MiB
   chunks) writing the same serialized messages in-process, open to close with an fsync.
   Every episode is read back with ``EpisodeReader.iter_raw`` and every message counted; a
   shortfall is reported as lost. Our writer stores JPEG chunks uncompressed on purpose, the
   bare one zstd-compresses all. Target: ours/bare >= 0.8, nothing lost.
3. Sustained recording in real time: two 640x480 cameras, each JPEG RGB (30 distinct frames
   prepared once with ``cv2`` and cycled) + raw 16UC1 depth (614 KB) + calibration at 30 Hz,
   and joint states at 500 Hz, published by synthetic publishers on one real-time schedule
   with the default congestion control of real nodes (DROP: a sample Zenoh cannot send is
   lost, and shows as a gap), recorded by a fresh recorder process for ``--minutes``
   (5 by default, 15 s with ``--quick``). Reported per topic: published, in the file, and the
   drops and gaps of the episode's ``episode/outcome`` record; target 0 lost. And the
   recorder's resident memory from ``/proc/PID/status``: peak (VmHWM) at the end against VmRSS
   after the first 10 s (3 s quick), target <= 1.2 (episodes stream to disk; nothing may
   grow with their length).

The exit code is 0 whatever the results (this is a report) unless something fails. Files go
to a fresh temporary directory (inside ``--dir`` if given), removed at the end (``--keep``
keeps it). The recorder process is always terminated, even when the benchmark fails.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import platform
import queue
import shutil
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import zenoh
from mcap.well_known import MessageEncoding
from mcap.writer import Writer as McapWriter
from mcap_protobuf.schema import register_schema
from report import pass_mark, proc_status, run_in_scratch, version
from rich.console import Console
from rich.table import Table

from roboreel.recorder.recorder_node import RecorderNode
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.schemas import builders
from roboreel.schemas.codec import set_ns
from roboreel.schemas.episode_meta import OUTCOME_TOPIC, EpisodeMetadata
from roboreel.schemas.messages import MESSAGE_TYPES, JointState, JointStates, RawImage
from roboreel.schemas.registry import REGISTRY
from roboreel.schemas.transport import Publisher, Subscriber, open_session

PREFIX = "bench"
KEY_EXPR = f"{PREFIX}/**"
JOINT_TOPIC = f"{PREFIX}/joint_states"
CAMERAS = ("cam0", "cam1")
JOINT_NAMES = [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1", "panda_finger_joint2"]
WIDTH, HEIGHT = 640, 480
JPEG_QUALITY = 90
POOL_FRAMES = 30
JOINT_HZ = 500.0
CAMERA_HZ = 30.0
T0_NS = 1_700_000_000_000_000_000
SEED = 20240601

PAYLOADS = (("100 B", 100, 0.25), ("10 KB", 10_000, 0.5), ("1 MB", 1_000_000, 0.5))
QUEUE_BYTES = 256_000_000  # our subscriber's queue holds at most this much (4096 samples by default)
RECORDER_TARGET = 0.8
RSS_TARGET = 1.2
QUIET_S = 3.0  # the recorder waits this long without a new sample before it closes a short episode

MB = 1e6


@dataclass(frozen=True)
class Sizes:
    pubsub_s: float  # publishing time per pub/sub case
    pubsub_repeats: int
    burst_s: float  # simulated seconds of the end-to-end burst
    burst_repeats: int
    sustained_s: float
    rss_early_s: float


FULL = Sizes(pubsub_s=2.0, pubsub_repeats=3, burst_s=60.0, burst_repeats=3, sustained_s=300.0, rss_early_s=10.0)
QUICK = Sizes(pubsub_s=0.3, pubsub_repeats=1, burst_s=20.0, burst_repeats=2, sustained_s=15.0, rss_early_s=3.0)


class BenchmarkError(RuntimeError):
    """A measurement could not be made (a session that does not connect, a recorder that died)."""


# --- data ------------------------------------------------------------------------------------
def make_rgb_frames(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """Camera-like rgb8 frames: a smooth gradient, a moving highlight, sensor noise on the lower half."""
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    gradient = np.stack([x / WIDTH * 200 + 20, y / HEIGHT * 180 + 30, (x + y) / (WIDTH + HEIGHT) * 150 + 60], axis=-1)
    half = HEIGHT // 2
    frames = []
    for i in range(n):
        cx, cy = WIDTH / 2 + 100 * np.cos(i / 3), HEIGHT / 2 + 60 * np.sin(i / 3)
        image = gradient.copy()
        image[..., 0] += 80 * np.exp(((x - cx) ** 2 + (y - cy) ** 2) * np.float32(-1 / (2 * 50.0**2)))
        image[half:] += rng.standard_normal(size=(HEIGHT - half, WIDTH, 3), dtype=np.float32) * np.float32(4.0)
        frames.append(np.clip(image, 0, 255).astype(np.uint8))
    return frames


def make_depth_frames(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """Depth like a table-top camera's, in 16-bit mm: a tilted plane, a moving box, noise, a few holes."""
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float64)
    plane = 0.9 + 0.4 * (HEIGHT - y) / HEIGHT + 0.02 * x / WIDTH
    frames = []
    for i in range(n):
        metres = plane.copy()
        bx, by = int(WIDTH / 2 + 120 * np.cos(i / 4)), int(HEIGHT / 2 + 50 * np.sin(i / 4))
        metres[by - 40 : by + 40, bx - 60 : bx + 60] -= 0.15
        metres += rng.normal(0.0, 0.002, size=metres.shape)
        metres[rng.random(size=metres.shape) < 0.01] = np.nan  # no reading
        frames.append(builders.depth_to_mm(metres))
    return frames


def joint_pool(rng: np.random.Generator, n: int) -> list[JointStates]:
    phase = rng.uniform(0, 2 * np.pi, size=len(JOINT_NAMES))
    out = []
    for k in range(n):
        s = k / JOINT_HZ
        pos, vel, eff = 0.8 * np.sin(s + phase), 0.8 * np.cos(s + phase), 5.0 * np.sin(0.3 * s + phase)
        out.append(
            JointStates(
                joints=[
                    JointState(name=name, position=float(p), velocity=float(v), effort=float(e))
                    for name, p, v, e in zip(JOINT_NAMES, pos, vel, eff, strict=True)
                ]
            )
        )
    return out


def intrinsics() -> np.ndarray:
    f = WIDTH / (2 * np.tan(np.radians(45) / 2))
    return np.array([[f, 0, WIDTH / 2], [0, f, HEIGHT / 2], [0, 0, 1.0]])


@dataclass
class Data:
    """Everything published, built once: JPEG frames, depth frames, joint states."""

    jpegs: list[bytes]
    depths: list[np.ndarray]
    joints: list[JointStates]


def build_data(rng: np.random.Generator) -> Data:
    frames = make_rgb_frames(rng, POOL_FRAMES)
    jpegs = [builders.jpeg_image("cam0", f, 0, JPEG_QUALITY).data for f in frames]
    return Data(jpegs, make_depth_frames(rng, POOL_FRAMES), joint_pool(rng, 500))


def sized_image(size: int, rng: np.random.Generator) -> RawImage:
    """A RawImage whose serialized size is ``size`` bytes (random data: nothing on the way compresses it)."""
    msg = RawImage(frame_id="cam", width=1, height=1, encoding="mono8", step=1)
    set_ns(msg.timestamp, T0_NS)
    n = max(0, size - msg.ByteSize() - 2)
    for _ in range(5):
        msg.data = rng.bytes(n)
        if msg.ByteSize() == size:
            break
        n = max(0, n + size - msg.ByteSize())
    return msg


# --- 1. typed pub/sub against raw Zenoh --------------------------------------------------------
@dataclass
class Flow:
    """One pub/sub measurement."""

    sent: int = 0
    delivered: int = 0
    dropped: int = 0
    gaps: int = 0
    seconds: float = float("inf")

    @property
    def rate(self) -> float:
        return self.delivered / self.seconds if self.seconds > 0 else 0.0


class Counter:
    """A subscriber callback that counts and remembers when the last sample came."""

    def __init__(self) -> None:
        self.n = 0
        self.last = 0.0

    def __call__(self, _sample: object) -> None:
        self.n += 1
        self.last = time.perf_counter()


class PayloadReader(Counter):
    """A raw subscriber callback that takes each sample's bytes (``payload.to_bytes()``; ZBytes has no buffer
    protocol), then counts: the least a subscriber does to use what it receives."""

    def __call__(self, sample: zenoh.Sample) -> None:
        sample.payload.to_bytes()
        self.n += 1
        self.last = time.perf_counter()


def _warm_up(put: Callable[[], object], delivered: Callable[[], int], timeout: float = 10.0) -> None:
    """Put until a sample arrives (the subscription has reached the publisher), then let stragglers land."""
    deadline = time.monotonic() + timeout
    while delivered() == 0:
        if time.monotonic() > deadline:
            raise BenchmarkError(f"no sample arrived within {timeout:g} s: the two sessions did not connect")
        put()
        time.sleep(0.01)
    time.sleep(0.1)


def _publish_for(put: Callable[[], object], seconds: float) -> tuple[int, float]:
    clock = time.perf_counter
    sent = 0
    start = clock()
    end = start + seconds
    while clock() < end:
        put()
        sent += 1
    return sent, start


def _settle(done: Callable[[], int], target: int, quiet: float = 2.0) -> None:
    """Wait until ``done() >= target``, or until it has not moved for ``quiet`` seconds."""
    last, since = -1, time.monotonic()
    while (n := done()) < target:
        if n != last:
            last, since = n, time.monotonic()
        elif time.monotonic() - since > quiet:
            return
        time.sleep(0.001)


def pubsub_raw(
    a: zenoh.Session, b: zenoh.Session, key: str, payload: bytes, seconds: float, *, read: bool = True
) -> Flow:
    counter = PayloadReader() if read else Counter()
    sub = b.declare_subscriber(key, counter)
    pub = a.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    try:
        put = functools.partial(pub.put, payload)
        _warm_up(put, lambda: counter.n)
        counter.n = 0
        sent, start = _publish_for(put, seconds)
        _settle(lambda: counter.n, sent)
        return Flow(sent, counter.n, sent - counter.n, 0, counter.last - start)
    finally:
        pub.undeclare()
        sub.undeclare()


def pubsub_ours(a: zenoh.Session, b: zenoh.Session, topic: str, msg: RawImage, seconds: float, qsize: int) -> Flow:
    counter = Counter()
    sub = Subscriber(b, topic, counter, decode=True, queue_size=qsize)
    pub = Publisher(a, topic, block=True)
    try:
        put = functools.partial(pub.put, msg)
        _warm_up(put, lambda: counter.n)
        sub.drain()
        counts = sub.counts[topic]
        base_n, base_dropped, base_gaps = counter.n, counts.dropped, counts.gaps
        sent, start = _publish_for(put, seconds)
        _settle(lambda: counter.n - base_n + counts.dropped - base_dropped, sent)
        return Flow(
            sent, counter.n - base_n, counts.dropped - base_dropped, counts.gaps - base_gaps, counter.last - start
        )
    finally:
        pub.close()
        sub.close()


@dataclass
class PubSubCase:
    label: str
    size: int
    target: float
    queue_size: int
    ours: Flow = field(default_factory=Flow)
    raw: Flow = field(default_factory=Flow)  # the subscriber reads each payload
    raw_unread: Flow = field(default_factory=Flow)  # the subscriber only counts samples

    @property
    def ratio(self) -> float:
        """Ours against the raw subscriber that reads its payloads (the target's baseline)."""
        return self.ours.rate / self.raw.rate if self.raw.rate > 0 else 0.0

    @property
    def ratio_unread(self) -> float:
        return self.ours.rate / self.raw_unread.rate if self.raw_unread.rate > 0 else 0.0


def bench_pubsub(sizes: Sizes, console: Console) -> list[PubSubCase]:
    rng = np.random.default_rng(SEED)
    port = free_port()
    a = open_session(listen=[f"tcp/127.0.0.1:{port}"])
    b = open_session(connect=[f"tcp/127.0.0.1:{port}"])
    cases = []
    n = 0
    try:
        for label, size, target in PAYLOADS:
            msg = sized_image(size, rng)
            payload = msg.SerializeToString()
            case = PubSubCase(label, len(payload), target, max(16, min(4096, QUEUE_BYTES // size)))
            start = time.perf_counter()
            for rep in range(sizes.pubsub_repeats):
                order = ("ours", "raw", "raw_unread") if rep % 2 == 0 else ("raw_unread", "raw", "ours")
                for who in order:
                    n += 1
                    topic = f"{PREFIX}{n}/cameras/cam/rgb"  # fresh key each run: nothing in flight from the last
                    if who == "ours":
                        flow = pubsub_ours(a, b, topic, msg, sizes.pubsub_s, case.queue_size)
                    else:
                        flow = pubsub_raw(a, b, topic, payload, sizes.pubsub_s, read=who == "raw")
                    if flow.rate > getattr(case, who).rate:
                        setattr(case, who, flow)
            console.print(f"  pub/sub {label}: measured in {time.perf_counter() - start:.1f} s", highlight=False)
            cases.append(case)
    finally:
        b.close()
        a.close()
    return cases


def pubsub_table(cases: list[PubSubCase], repeats: int) -> Table:
    table = Table(
        title=f"1. Typed pub/sub vs raw Zenoh: 2 peers on loopback, CongestionControl.BLOCK, best of {repeats}",
        title_justify="left",
    )
    table.add_column("payload")
    table.add_column("method", no_wrap=True)
    for name in ("bytes", "queue", "sent", "delivered", "dropped", "gaps", "msg/s", "MB/s", "ours/this"):
        table.add_column(name, justify="right")
    for case in cases:
        rows = (("ours: Publisher.put -> Subscriber", case.ours),
                ("raw: put -> callback reading the bytes", case.raw),
                ("raw: put -> callback only counting", case.raw_unread))  # fmt: skip
        for idx, (name, flow) in enumerate(rows):
            ratio = ""
            if idx == 1:
                style = "green" if case.ratio >= case.target else "red"
                ratio = f"[{style}]{case.ratio:.2f}[/{style}]"
            elif idx == 2:
                ratio = f"{case.ratio_unread:.2f}"
            table.add_row(
                case.label if idx == 0 else "",
                name,
                f"{case.size:,}",
                f"{case.queue_size:,}" if idx == 0 else "",
                f"{flow.sent:,}",
                f"{flow.delivered:,}",
                f"{flow.dropped:,}",
                f"{flow.gaps:,}",
                f"{flow.rate:,.0f}",
                f"{flow.rate * case.size / MB:,.1f}",
                ratio,
                end_section=idx == len(rows) - 1,
            )
    return table


# --- the recorder process --------------------------------------------------------------------
def free_port() -> int:
    """A TCP port on 127.0.0.1 that the OS says is free now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_subscribed(session: zenoh.Session, key: str, timeout: float = 15.0) -> None:
    """Wait until a subscriber somewhere matches ``key`` (its declaration has reached this session)."""
    pub = session.declare_publisher(key)
    try:
        deadline = time.monotonic() + timeout
        while not pub.matching_status.matching:
            if time.monotonic() > deadline:
                raise BenchmarkError(f"no subscriber matched {key} within {timeout:g} s")
            time.sleep(0.01)
    finally:
        pub.undeclare()


def proc_cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process, from /proc/PID/stat."""
    text = Path(f"/proc/{pid}/stat").read_text()
    fields = text[text.rindex(")") + 2 :].split()  # fields[0] is field 3 (state)
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class RecorderProcess:
    """A recorder in a process of its own, driven by JSON lines on its stdin; always terminated on exit."""

    def __init__(self, endpoint: str, out_dir: Path, log_path: Path) -> None:
        self.log_path = log_path
        self._log: IO[str] = open(log_path, "w")  # noqa: SIM115 - closed in close()
        self.proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--recorder-child", endpoint, str(out_dir)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._log,
            text=True,
            bufsize=1,
        )
        self._lines: queue.Queue[str | None] = queue.Queue()
        self._reader = threading.Thread(target=self._read, name="recorder-stdout", daemon=True)
        self._reader.start()
        try:
            self.pid = int(self._reply(60.0)["ready"])
        except BaseException:
            self.close()
            raise

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self._lines.put(line)
        self._lines.put(None)

    def _reply(self, timeout: float) -> dict[str, Any]:
        try:
            line = self._lines.get(timeout=timeout)
        except queue.Empty:
            raise BenchmarkError(f"the recorder did not answer within {timeout:g} s; see {self.log_path}") from None
        if line is None:
            self.proc.wait(5)
            tail = self.log_path.read_text()[-2000:]
            raise BenchmarkError(f"the recorder exited ({self.proc.returncode}):\n{tail}")
        reply = json.loads(line)
        if "error" in reply:
            raise BenchmarkError(f"the recorder failed: {reply['error']}")
        return reply

    def request(self, timeout: float = 60.0, **command: Any) -> dict[str, Any]:
        assert self.proc.stdin is not None
        self.proc.stdin.write(json.dumps(command) + "\n")
        self.proc.stdin.flush()
        return self._reply(timeout)

    def close(self) -> None:
        try:
            if self.proc.poll() is None:
                with contextlib.suppress(BenchmarkError, OSError, ValueError):
                    self.request(timeout=15.0, op="exit")
                try:
                    self.proc.wait(10)
                except subprocess.TimeoutExpired:
                    self.proc.terminate()
                    try:
                        self.proc.wait(5)
                    except subprocess.TimeoutExpired:
                        self.proc.kill()
                        self.proc.wait(5)
        finally:
            self._log.close()

    def __enter__(self) -> RecorderProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def child_main(endpoint: str, out_dir: str) -> int:
    """The recorder process: a session connected to the benchmark's, a RecorderNode on ``bench/**``."""
    session = open_session(connect=[endpoint])
    node = RecorderNode(session, out_dir, (KEY_EXPR,))
    base: dict[str, int] = {}

    def seen() -> dict[str, int]:
        return {t: c.received + c.dropped + c.gaps for t, c in node.topic_counts().items()}

    def handle(command: dict[str, Any]) -> dict[str, Any]:
        nonlocal base
        op = command["op"]
        if op == "start":
            meta = EpisodeMetadata(episode_id=command["episode_id"], source="teleop", task_id="bench")
            path = node.start(meta)
            base = seen()
            return {"started": str(path)}
        if op == "stop":
            expected: dict[str, int] = command["expected"]

            def arrived() -> int:
                now = seen()
                return sum(min(n, now.get(t, 0) - base.get(t, 0)) for t, n in expected.items())

            _settle(arrived, sum(expected.values()), quiet=command.get("quiet", QUIET_S))
            path, counts = node.finish("success", settle=10.0)
            return {
                "closed": time.monotonic(),
                "path": str(path),
                "messages": counts.messages,
                "dropped": counts.dropped,
                "gaps": counts.gaps,
                "notes": counts.notes[:5],
                "write_errors": node.write_errors[:5],
            }
        if op == "exit":
            return {"bye": True}
        raise ValueError(f"unknown op {op!r}")

    try:
        print(json.dumps({"ready": os.getpid()}), flush=True)
        for line in sys.stdin:
            command = json.loads(line)
            try:
                reply = handle(command)
            except Exception as exc:  # the benchmark reports it and stops
                reply = {"error": f"{type(exc).__name__}: {exc}"}
            print(json.dumps(reply), flush=True)
            if command.get("op") == "exit":
                break
    finally:
        node.close()
        session.close()
    return 0


@dataclass
class FileCount:
    messages: dict[str, int]
    payload: dict[str, int]  # bytes per topic
    size: int
    dropped: dict[str, int]
    gaps: dict[str, int]


def count_episode(path: Path, topics: list[str]) -> FileCount:
    """Every message of ``topics`` in the episode, read back and counted, and its outcome record's drops and gaps."""
    counts = dict.fromkeys(topics, 0)
    nbytes = dict.fromkeys(topics, 0)
    with EpisodeReader(path) as reader:
        for raw in reader.iter_raw(topics):
            counts[raw.topic] += 1
            nbytes[raw.topic] += len(raw.data)
        outcome = None
        for m in reader.messages([OUTCOME_TOPIC]):
            outcome = m.message
    if outcome is None:
        raise BenchmarkError(f"{path} has no {OUTCOME_TOPIC} record")
    return FileCount(counts, nbytes, path.stat().st_size, dict(outcome.dropped), dict(outcome.gaps))


# --- 2. the recorder end to end against the bare writer ----------------------------------------
@dataclass
class Burst:
    """Messages already serialized, in publishing order: (topic, bytes, stamp)."""

    topics: dict[str, str]  # topic -> type name
    items: list[tuple[str, bytes, int]]

    @property
    def counts(self) -> dict[str, int]:
        out = dict.fromkeys(self.topics, 0)
        for topic, _, _ in self.items:
            out[topic] += 1
        return out

    @property
    def payload_bytes(self) -> int:
        return sum(len(b) for _, b, _ in self.items)


def build_burst(data: Data, seconds: float) -> Burst:
    events: list[tuple[int, int, str, bytes]] = []
    joint_period = int(1e9 / JOINT_HZ)
    for k in range(int(seconds * JOINT_HZ)):
        t = T0_NS + k * joint_period
        msg = data.joints[k % len(data.joints)]
        set_ns(msg.timestamp, t)
        events.append((t, 0, JOINT_TOPIC, msg.SerializeToString()))
    camera_period = int(1e9 / CAMERA_HZ)
    topics = {JOINT_TOPIC: "foxglove.JointStates"}
    for c, camera in enumerate(CAMERAS):
        topic = f"{PREFIX}/cameras/{camera}/rgb/compressed"
        topics[topic] = REGISTRY.type_name(topic)
        offset = c * camera_period // len(CAMERAS)
        for i in range(int(seconds * CAMERA_HZ)):
            t = T0_NS + offset + i * camera_period
            msg = MESSAGE_TYPES["foxglove.CompressedImage"](
                frame_id=camera, format="jpeg", data=data.jpegs[(i + 7 * c) % len(data.jpegs)]
            )
            set_ns(msg.timestamp, t)
            events.append((t, 1 + c, topic, msg.SerializeToString()))
    events.sort(key=lambda e: (e[0], e[1]))
    return Burst(topics, [(topic, payload, t) for t, _, topic, payload in events])


def _fsync_close(f: IO[bytes]) -> None:
    f.flush()
    os.fsync(f.fileno())
    f.close()


def bare_write(burst: Burst, path: Path) -> float:
    start = time.perf_counter()
    f = open(path, "wb")  # noqa: SIM115 - closed (after fsync) inside the timed region
    w = McapWriter(f)  # defaults: zstd, 1 MiB chunks
    w.start()
    schemas: dict[str, int] = {}
    channels: dict[str, int] = {}
    for topic, type_name in burst.topics.items():
        if type_name not in schemas:
            schemas[type_name] = register_schema(w, MESSAGE_TYPES[type_name])
        channels[topic] = w.register_channel(topic, MessageEncoding.Protobuf, schemas[type_name])
    add = w.add_message
    sequence = dict.fromkeys(channels, 0)
    for topic, payload, t in burst.items:
        add(channel_id=channels[topic], log_time=t, data=payload, publish_time=t, sequence=sequence[topic])
        sequence[topic] += 1
    w.finish()
    _fsync_close(f)
    return time.perf_counter() - start


@dataclass
class RecorderRun:
    seconds: float  # first put to episode closed
    publish_s: float
    recorder_cpu_s: float
    file: FileCount
    reply: dict[str, Any]


def recorder_write(recorder: RecorderProcess, session: zenoh.Session, burst: Burst, episode_id: str) -> RecorderRun:
    publishers = {topic: Publisher(session, topic, block=True) for topic in burst.topics}
    try:
        items = [(publishers[topic].put_serialized, payload, t) for topic, payload, t in burst.items]
        recorder.request(op="start", episode_id=episode_id)
        cpu0 = proc_cpu_s(recorder.pid)
        start = time.monotonic()  # CLOCK_MONOTONIC: the recorder's "closed" is on the same clock
        for put, payload, t in items:
            put(payload, t)
        published = time.monotonic()
        reply = recorder.request(timeout=600.0, op="stop", expected=burst.counts)
        cpu = proc_cpu_s(recorder.pid) - cpu0
    finally:
        for pub in publishers.values():
            pub.close()
    path = Path(reply["path"])
    run = RecorderRun(reply["closed"] - start, published - start, cpu, count_episode(path, list(burst.topics)), reply)
    path.unlink()
    return run


@dataclass
class RecorderResult:
    burst: Burst
    runs: list[RecorderRun]
    bare_s: float
    bare_file: int

    @property
    def ours(self) -> RecorderRun:
        """The fastest run."""
        return min(self.runs, key=lambda r: r.seconds)

    @property
    def ratio(self) -> float:
        return self.bare_s / self.ours.seconds

    def lost_in(self, run: RecorderRun) -> int:
        return sum(n - run.file.messages.get(t, 0) for t, n in self.burst.counts.items())

    @property
    def lost(self) -> int:
        """Messages missing from the file, in the worst run."""
        return max(self.lost_in(r) for r in self.runs)


def bench_recorder(sizes: Sizes, data: Data, directory: Path, console: Console) -> RecorderResult:
    burst = build_burst(data, sizes.burst_s)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    session = open_session(listen=[endpoint])
    runs: list[RecorderRun] = []
    bare_best = float("inf")
    bare_file = 0
    try:
        start = time.perf_counter()
        with RecorderProcess(endpoint, directory, directory / "recorder-burst.log") as recorder:
            wait_subscribed(session, JOINT_TOPIC)
            for rep in range(sizes.burst_repeats):
                order = ("ours", "bare") if rep % 2 == 0 else ("bare", "ours")
                for who in order:
                    if who == "ours":
                        runs.append(recorder_write(recorder, session, burst, f"bench-burst-{rep}"))
                    else:
                        path = directory / f"bare-{rep}.mcap"
                        bare_best = min(bare_best, bare_write(burst, path))
                        bare_file = path.stat().st_size
                        path.unlink()
        console.print(f"  recorder end to end: measured in {time.perf_counter() - start:.1f} s", highlight=False)
    finally:
        session.close()
    return RecorderResult(burst, runs, bare_best, bare_file)


def recorder_table(r: RecorderResult) -> Table:
    burst, ours = r.burst, r.ours
    n, payload = len(burst.items), burst.payload_bytes
    table = Table(
        title=f"2. Recorder end to end (separate process) vs bare mcap Writer, same {n:,} serialized messages, "
        f"best of {len(r.runs)}",
        title_justify="left",
    )
    table.add_column("method", no_wrap=True)
    for name in ("messages", "payload MB", "seconds", "msg/s", "MB/s", "in file", "lost", "file MB", "ours/bare"):
        table.add_column(name, justify="right")
    style = "green" if r.ratio >= RECORDER_TARGET else "red"
    lost = r.lost
    table.add_row(
        "ours: put_serialized -> RecorderNode process, closed",
        f"{n:,}",
        f"{payload / MB:,.1f}",
        f"{ours.seconds:.3f}",
        f"{n / ours.seconds:,.0f}",
        f"{payload / MB / ours.seconds:,.1f}",
        f"{sum(ours.file.messages.values()):,}",
        f"[{'green' if lost == 0 else 'red'}]{lost:,}[/]",
        f"{ours.file.size / MB:,.1f}",
        f"[{style}]{r.ratio:.2f}[/{style}]",
    )
    table.add_row(
        "bare: mcap Writer.add_message, in-process",
        f"{n:,}",
        f"{payload / MB:,.1f}",
        f"{r.bare_s:.3f}",
        f"{n / r.bare_s:,.0f}",
        f"{payload / MB / r.bare_s:,.1f}",
        "",
        "",
        f"{r.bare_file / MB:,.1f}",
        "",
    )
    return table


# --- 3. sustained recording in real time --------------------------------------------------------
@dataclass
class StreamSpec:
    """One periodic source: publishes every ``period_ns`` (its topics at once)."""

    name: str
    period_ns: int
    offset_ns: int
    publish: Callable[[int, int], None]  # (index, stamp)


@dataclass
class SustainedResult:
    seconds: float
    published: dict[str, int]
    file: FileCount
    rss_early: int
    rss_early_at: float
    rss_end: int
    hwm_end: int
    rss_max_sampled: int
    recorder_cpu_s: float
    publisher_cpu_s: float
    late_max_ms: float
    late_events: int
    ticks: int
    reply: dict[str, Any]

    @property
    def rss_ratio(self) -> float:
        return self.hwm_end / self.rss_early if self.rss_early else float("inf")

    def missing(self, topic: str) -> int:
        return self.published[topic] - self.file.messages.get(topic, 0)

    @property
    def losses(self) -> int:
        return (
            sum(max(0, self.missing(t)) for t in self.published)
            + sum(self.file.dropped.values())
            + sum(self.file.gaps.values())
        )


def sustained_streams(session: zenoh.Session, data: Data, published: dict[str, int]) -> tuple[list[StreamSpec], list]:
    """The synthetic robot: joint states at 500 Hz, two cameras (JPEG + depth + calibration) at 30 Hz."""
    closers = []

    def publisher(topic: str) -> Publisher:
        pub = Publisher(session, topic)  # the default, as real nodes: CongestionControl.DROP
        published[topic] = 0
        closers.append(pub)
        return pub

    joint_pub = publisher(JOINT_TOPIC)
    joints = data.joints

    def publish_joints(i: int, stamp: int) -> None:
        msg = joints[i % len(joints)]
        set_ns(msg.timestamp, stamp)
        joint_pub.put(msg)
        published[JOINT_TOPIC] += 1

    specs = [StreamSpec("joint_states", int(1e9 / JOINT_HZ), 0, publish_joints)]
    k = intrinsics()
    camera_period = int(1e9 / CAMERA_HZ)
    for c, camera in enumerate(CAMERAS):
        base = f"{PREFIX}/cameras/{camera}"
        topics = (f"{base}/rgb/compressed", f"{base}/depth", f"{base}/calibration")
        pubs = [publisher(t) for t in topics]
        rgb = [MESSAGE_TYPES["foxglove.CompressedImage"](frame_id=camera, format="jpeg", data=j) for j in data.jpegs]
        depth = [builders.raw_image(camera, d, "16UC1", 0) for d in data.depths]
        calib = builders.calibration(camera, k, WIDTH, HEIGHT, 0)
        shift = 11 * c  # the two cameras show different frames

        def publish_camera(
            i: int, stamp: int, pubs=pubs, topics=topics, rgb=rgb, depth=depth, calib=calib, shift=shift
        ) -> None:
            for pub, topic, msg in zip(
                pubs, topics, (rgb[(i + shift) % len(rgb)], depth[(i + shift) % len(depth)], calib), strict=True
            ):
                set_ns(msg.timestamp, stamp)
                pub.put(msg)
                published[topic] += 1

        specs.append(StreamSpec(camera, camera_period, 1_000_000 + c * camera_period // 2, publish_camera))
    return specs, closers


def bench_sustained(sizes: Sizes, data: Data, directory: Path, console: Console) -> SustainedResult:
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    session = open_session(listen=[endpoint])
    published: dict[str, int] = {}
    try:
        specs, closers = sustained_streams(session, data, published)
        try:
            with RecorderProcess(endpoint, directory, directory / "recorder-sustained.log") as recorder:
                wait_subscribed(session, JOINT_TOPIC)
                recorder.request(op="start", episode_id="bench-sustained")
                pid = recorder.pid
                cpu0, pcpu0 = proc_cpu_s(pid), time.process_time()
                rss_early = 0
                rss_max = 0
                late_max = 0
                late_events = 0
                ticks = 0
                clock = time.monotonic_ns
                start = clock()
                end = start + int(sizes.sustained_s * 1e9)
                early_at = start + int(sizes.rss_early_s * 1e9)
                next_sample = start
                due = [start + s.offset_ns for s in specs]
                index = [0] * len(specs)
                console.print(
                    f"  sustained: recording {sizes.sustained_s:g} s in real time (recorder pid {pid}) ...",
                    highlight=False,
                )
                while True:
                    now = clock()
                    if now >= end:
                        break
                    if now >= next_sample:
                        rss = proc_status(pid)["VmRSS"]
                        rss_max = max(rss_max, rss)
                        if not rss_early and now >= early_at:
                            rss_early = rss
                        next_sample += 500_000_000
                    i = min(range(len(specs)), key=due.__getitem__)
                    wait = due[i] - now
                    if wait > 0:
                        time.sleep(min(wait, next_sample - now, end - now) / 1e9)
                        continue
                    late = -wait
                    late_max = max(late_max, late)
                    late_events += late > 5_000_000
                    specs[i].publish(index[i], time.time_ns())
                    index[i] += 1
                    due[i] += specs[i].period_ns
                    ticks += 1
                elapsed = (clock() - start) / 1e9
                publisher_cpu = time.process_time() - pcpu0
                reply = recorder.request(timeout=600.0, op="stop", expected=published, quiet=QUIET_S)
                cpu = proc_cpu_s(pid) - cpu0
                status = proc_status(pid)
                if not rss_early:  # a run shorter than the early mark
                    rss_early = status["VmRSS"]
        finally:
            for pub in closers:
                pub.close()
    finally:
        session.close()
    path = Path(reply["path"])
    file = count_episode(path, list(published))
    path.unlink()
    return SustainedResult(
        elapsed,
        published,
        file,
        rss_early,
        sizes.rss_early_s,
        status["VmRSS"],
        status["VmHWM"],
        rss_max,
        cpu,
        publisher_cpu,
        late_max / 1e6,
        late_events,
        ticks,
        reply,
    )


def sustained_table(r: SustainedResult) -> Table:
    table = Table(
        title=f"3. Sustained real-time recording, {r.seconds:.0f} s, recorder in its own process, DROP publishers",
        title_justify="left",
    )
    table.add_column("topic")
    for name in ("rate Hz", "published", "in file", "missing", "dropped (outcome)", "gaps (outcome)", "MB/s"):
        table.add_column(name, justify="right")
    for topic, n in r.published.items():
        missing = r.missing(topic)
        dropped = r.file.dropped.get(topic, 0)
        gaps = r.file.gaps.get(topic, 0)
        bad = missing or dropped or gaps
        style = "red" if bad else "green"
        table.add_row(
            topic,
            f"{n / r.seconds:,.1f}",
            f"{n:,}",
            f"{r.file.messages.get(topic, 0):,}",
            f"[{style}]{missing:,}[/{style}]",
            f"[{style}]{dropped:,}[/{style}]",
            f"[{style}]{gaps:,}[/{style}]",
            f"{r.file.payload.get(topic, 0) / MB / r.seconds:,.2f}",
        )
    return table


# --- report ----------------------------------------------------------------------------------
def run(sizes: Sizes, directory: Path, console: Console) -> None:
    free = shutil.disk_usage(directory).free
    need = 45 * MB * sizes.sustained_s + 2e9  # the sustained episode stores about 40 MB/s at most
    if free < need:
        raise SystemExit(
            f"error: {directory} has {free / 1e9:.1f} GB free; this benchmark needs {need / 1e9:.1f} GB "
            "(shorten --minutes or pass --dir elsewhere)"
        )
    console.print(
        f"python {platform.python_version()}, eclipse-zenoh {version('eclipse-zenoh')}, mcap {version('mcap')}, "
        f"protobuf {version('protobuf')}, zstandard {version('zstandard')}, {os.cpu_count()} CPUs, "
        f"load {os.getloadavg()[0]:.1f}, scratch {directory} ({free / 1e9:.0f} GB free)",
        highlight=False,
    )
    start = time.perf_counter()
    data = build_data(np.random.default_rng(SEED))
    console.print(
        f"data: {POOL_FRAMES} distinct {WIDTH}x{HEIGHT} JPEG frames (q{JPEG_QUALITY}, avg "
        f"{np.mean([len(j) for j in data.jpegs]):,.0f} B), {POOL_FRAMES} depth frames (16UC1, "
        f"{WIDTH * HEIGHT * 2:,} B), joint states {data.joints[0].ByteSize():,} B; built in "
        f"{time.perf_counter() - start:.1f} s",
        highlight=False,
    )

    pubsub = bench_pubsub(sizes, console)
    console.print()
    console.print(pubsub_table(pubsub, sizes.pubsub_repeats))
    console.print(
        "ours: Publisher(block=True).put(foxglove.RawImage) -> Subscriber(decode=True) callback; raw: "
        "declare_publisher(BLOCK).put(the same bytes) -> declare_subscriber callback that reads the bytes "
        "(sample.payload.to_bytes(), the targets' baseline) or only counts. Both sessions live in this process; "
        "rate = delivered / (last delivery - first put).",
        highlight=False,
    )

    rec = bench_recorder(sizes, data, directory, console)
    console.print()
    console.print(recorder_table(rec))
    ours = rec.ours
    n = len(rec.burst.items)
    console.print(
        f"burst: {sizes.burst_s:g} s simulated, joint states at {JOINT_HZ:g} Hz + {len(CAMERAS)} JPEG cameras at "
        f"{CAMERA_HZ:g} Hz. Ours: publishing took {ours.publish_s:.3f} s ({n / ours.publish_s:,.0f} msg/s, "
        f"blocking), the recorder process used {ours.recorder_cpu_s:.2f} CPU s "
        f"({ours.recorder_cpu_s / ours.seconds:.0%} of a core); its outcome record: dropped {ours.file.dropped or 0}, "
        f"gaps {ours.file.gaps or 0}. Our writer stores JPEG chunks uncompressed, the bare one zstd-compresses "
        "everything; both fsync on close.",
        highlight=False,
    )
    if ours.reply.get("write_errors"):
        console.print(f"recorder write errors: {ours.reply['write_errors']}", highlight=False)

    sus = bench_sustained(sizes, data, directory, console)
    console.print()
    console.print(sustained_table(sus))
    payload = sum(sus.file.payload.values())
    console.print(
        f"episode: {sus.file.size / MB:,.0f} MB on disk ({sus.file.size / MB / sus.seconds:,.1f} MB/s), payload "
        f"{payload / MB:,.0f} MB ({payload / MB / sus.seconds:,.1f} MB/s). "
        f"Publishers: {sus.ticks:,} ticks, latest {sus.late_max_ms:.1f} ms behind schedule, {sus.late_events} ticks "
        f"over 5 ms late, {sus.publisher_cpu_s / sus.seconds:.0%} of a core. Recorder: "
        f"{sus.recorder_cpu_s / sus.seconds:.0%} of a core; RSS after {sus.rss_early_at:g} s "
        f"{sus.rss_early / MB:,.0f} MB, at the end {sus.rss_end / MB:,.0f} MB, peak (VmHWM) {sus.hwm_end / MB:,.0f} MB "
        f"(max sampled every 0.5 s while recording {sus.rss_max_sampled / MB:,.0f} MB).",
        highlight=False,
    )
    if sus.reply.get("notes") or sus.reply.get("write_errors"):
        console.print(
            f"recorder notes: {sus.reply.get('notes')} errors: {sus.reply.get('write_errors')}", highlight=False
        )

    console.print("\n[bold]Targets[/bold]")
    for case in pubsub:
        console.print(
            f"typed pub/sub ours/raw ({case.label}) {case.ratio:.2f} >= {case.target:g} "
            f"(against a raw subscriber that does not read the payload: {case.ratio_unread:.2f}): "
            f"{pass_mark(case.ratio >= case.target)}",
            highlight=False,
        )
    console.print(
        f"recorder ours/bare (end to end) {rec.ratio:.2f} >= {RECORDER_TARGET:g}: "
        f"{pass_mark(rec.ratio >= RECORDER_TARGET)}",
        highlight=False,
    )
    lost = rec.lost
    console.print(f"recorder messages lost (end to end) {lost} == 0: {pass_mark(lost == 0)}", highlight=False)
    console.print(
        f"sustained drops + gaps + missing ({sus.seconds:.0f} s) {sus.losses} == 0: {pass_mark(sus.losses == 0)}",
        highlight=False,
    )
    console.print(
        f"recorder RSS peak / after {sus.rss_early_at:g} s {sus.rss_ratio:.2f} <= {RSS_TARGET:g}: "
        f"{pass_mark(sus.rss_ratio <= RSS_TARGET)}",
        highlight=False,
    )


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--recorder-child"]:
        return child_main(*argv[1:3])
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--quick", action="store_true", help="short runs and a 15 s sustained recording (< 60 s)")
    parser.add_argument("--minutes", type=float, default=None, help="length of the sustained recording (default 5)")
    parser.add_argument("--dir", type=Path, default=None, help="scratch directory (default: a temporary one)")
    parser.add_argument("--keep", action="store_true", help="keep the scratch directory (recorder logs)")
    args = parser.parse_args(argv)
    sizes = QUICK if args.quick else FULL
    if args.minutes is not None:
        if args.minutes <= 0:
            parser.error("--minutes must be positive")
        sizes = Sizes(**{**sizes.__dict__, "sustained_s": args.minutes * 60.0})
    return run_in_scratch(functools.partial(run, sizes), "roboreel-record-", args.dir, args.keep)


if __name__ == "__main__":
    sys.exit(main())
