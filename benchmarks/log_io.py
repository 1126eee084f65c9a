"""Episode log I/O benchmark: roboreel's writer and reader against the bare ``mcap`` library.

Run ``python benchmarks/log_io.py`` (about 1 to 3 minutes on a 2-core machine) or
``python benchmarks/log_io.py --quick`` (under 30 s, used by a smoke test).

What is measured, and why
-------------------------
roboreel wraps ``mcap`` twice: ``EpisodeWriter`` adds crash safety (``.part`` file, per-lane
chunks flushed every 1 MiB or every 1 s, fsync and rename on close) and
``EpisodeReader`` adds typed decoding, damaged-file fallback and an indexed ``latest_at``.
None of that may cost much speed, so every number here is ours *against the bare library
on identical data in the same run*:

* Payload cases, each on its registry topic:
  (a) 640x480 ``foxglove.RawImage`` frames, rgb8 (``panda/cameras/agentview/rgb``): a smooth
      gradient with a moving highlight and sensor-like noise on the lower half (fixed seed),
      so zstd compresses it to about half, like a real camera and unlike a constant image;
  (b) the same frames as JPEG (``cv2.imencode``, quality 90), ``foxglove.CompressedImage``
      (``panda/cameras/agentview/rgb/compressed``);
  (c) ``foxglove.JointStates`` with 9 joints (name, position, velocity, effort) at 100 Hz
      (``panda/joint_states``).
* Writing, as messages/s and payload MB/s (payload = serialized message bytes):
  ``EpisodeWriter.write`` (protobuf objects) against ``mcap_protobuf.writer.Writer.write_message``,
  and ``EpisodeWriter.write_serialized`` (bytes, what the Zenoh recorder calls) against
  ``mcap.writer.Writer.add_message`` with the same bytes. Both sides use zstd chunks of 1 MiB
  and the time covers opening, every message and closing, *including an fsync* on both sides
  (our ``close`` always fsyncs, so the bare baseline does too, or it would be measured
  against a writer that promises less).
  Our writer stores JPEG/video chunks uncompressed on purpose (zstd cannot shrink JPEG, it
  only costs CPU), while the bare writer zstd-compresses everything: that is why case (b)
  can beat the bare writer. The bare file is smaller here because these synthetic frames
  share a static, noise-free background, so their JPEGs share bytes zstd can find.
* Reading our file back with both readers (same bytes on disk, so only the reader differs):
  ``EpisodeReader.messages`` against ``make_reader(...).iter_decoded_messages`` with
  ``mcap_protobuf``'s ``DecoderFactory`` (decoded protobuf), and ``EpisodeReader.iter_raw``
  against ``make_reader(...).iter_messages`` (bytes only). Opening the file is included.
  Every read counts the messages (and raw bytes) it got back and fails the run if they do
  not equal what was written, so a broken reader cannot look fast.
* Random access: ``EpisodeReader.latest_at`` at random times in an episode of at least
  ``--seek-gb`` GB on disk (raw RGB frames at 30 Hz interleaved with joint states at 100 Hz,
  written with our writer, so chunks mix both topics as in a real recording), against the
  naive use of the library, ``next(SeekingReader.iter_messages(topics=[t], ending_before=t+1,
  reverse=True))`` plus decoding. Every answer is checked against the known write times.

Each throughput number is the best of ``repeats`` runs, ours and bare alternating (ours
first in even runs, bare first in odd ones), to resist noise on a small machine. The files
are read from the page cache (they were just written), so reads measure CPU, not the disk.
The target is ours/bare >= 0.8 for writing and reading, and latest_at p95 <= 5 ms.
The exit code is 0 whatever the results (this is a report) unless something fails.

Files go to a fresh temporary directory (inside ``--dir`` if given) that is removed at the
end (``--keep`` keeps it). The run first checks for 3 GB free per GB of seek file (3 GB by
default) and stops with an error if there is less.
"""

from __future__ import annotations

import bisect
import functools
import gc
import os
import platform
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import BinaryIO

import cv2
import numpy as np
from google.protobuf.message import Message
from mcap.reader import SeekingReader, make_reader
from mcap.well_known import MessageEncoding
from mcap.writer import Writer as McapWriter
from mcap_protobuf.decoder import DecoderFactory
from mcap_protobuf.schema import register_schema
from mcap_protobuf.writer import Writer as ProtobufWriter
from report import pass_mark, run_in_scratch, scratch_parser, version
from rich.console import Console
from rich.table import Table

from roboreel.recorder.episode_writer import EpisodeWriter
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.schemas.codec import set_ns, to_ns
from roboreel.schemas.episode_meta import EpisodeMetadata
from roboreel.schemas.messages import CompressedImage, JointState, JointStates, RawImage

RGB_TOPIC = "panda/cameras/agentview/rgb"
JPEG_TOPIC = "panda/cameras/agentview/rgb/compressed"
JOINT_TOPIC = "panda/joint_states"
JOINT_NAMES = [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1", "panda_finger_joint2"]

WIDTH, HEIGHT = 640, 480
CAMERA_PERIOD_NS = 1_000_000_000 // 30
JOINT_PERIOD_NS = 10_000_000  # 100 Hz
T0_NS = 1_700_000_000_000_000_000
POOL_FRAMES = 64  # distinct frames, cycled: more than a 1 MiB chunk of JPEGs holds, so zstd sees no repeats
JPEG_QUALITY = 90
SEED = 20240601

WRITER_TARGET = 0.8
READER_TARGET = 0.8
SEEK_TARGET_MS = 5.0
FREE_PER_SEEK_GB = 3.0  # free space needed per GB of seek file: 3 GB for the default run
MIN_FREE_GB = 0.5

MB = 1e6
GB = 1e9


@dataclass(frozen=True)
class Sizes:
    raw_frames: int
    jpeg_frames: int
    joint_messages: int
    repeats: int
    seeks: int
    naive_seeks: int
    seek_gb: float


FULL = Sizes(raw_frames=300, jpeg_frames=4000, joint_messages=40_000, repeats=5, seeks=200, naive_seeks=20, seek_gb=1.0)
QUICK = Sizes(raw_frames=40, jpeg_frames=400, joint_messages=4_000, repeats=3, seeks=50, naive_seeks=10, seek_gb=0.1)


class BenchmarkError(RuntimeError):
    """A measurement produced a wrong result (wrong count, wrong message)."""


@dataclass
class Case:
    """One payload kind: the same messages go to ours and to the bare library."""

    label: str
    topic: str
    message_type: type[Message]
    messages: list[Message]
    times: list[int]
    serialized: list[bytes] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.serialized = [m.SerializeToString() for m in self.messages]

    @property
    def type_name(self) -> str:
        return self.message_type.DESCRIPTOR.full_name

    @property
    def count(self) -> int:
        return len(self.messages)

    @property
    def payload_bytes(self) -> int:
        return sum(len(b) for b in self.serialized)


@dataclass
class Pair:
    """Best-of-N seconds for ours and for the bare library on one operation."""

    operation: str
    ours_s: float = float("inf")
    bare_s: float = float("inf")
    ours_file: int = 0
    bare_file: int = 0

    @property
    def ratio(self) -> float:
        """ours/bare throughput (>1: ours is faster)."""
        return self.bare_s / self.ours_s


# --- data ------------------------------------------------------------------------------------
def make_frames(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """Camera-like rgb8 frames: smooth gradient, a moving highlight, noisy lower half."""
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


def encode_jpeg(frame: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(frame, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise BenchmarkError("cv2.imencode failed")
    return buf.tobytes()


def raw_image(data: bytes, t: int) -> RawImage:
    msg = RawImage(frame_id="agentview", width=WIDTH, height=HEIGHT, encoding="rgb8", step=WIDTH * 3, data=data)
    set_ns(msg.timestamp, t)
    return msg


def jpeg_image(data: bytes, t: int) -> CompressedImage:
    msg = CompressedImage(frame_id="agentview", format="jpeg", data=data)
    set_ns(msg.timestamp, t)
    return msg


def joint_states(rng: np.random.Generator, n: int, t_start: int) -> tuple[list[JointStates], list[int]]:
    phase = rng.uniform(0, 2 * np.pi, size=len(JOINT_NAMES))
    times = [t_start + k * JOINT_PERIOD_NS for k in range(n)]
    out = []
    for k, t in enumerate(times):
        s = k * JOINT_PERIOD_NS / 1e9
        pos = 0.8 * np.sin(0.5 * s + phase)
        vel = 0.4 * np.cos(0.5 * s + phase)
        eff = 5.0 * np.sin(0.3 * s + phase) + rng.normal(0.0, 0.05, size=len(JOINT_NAMES))
        msg = JointStates(
            joints=[
                JointState(name=name, position=float(p), velocity=float(v), effort=float(e))
                for name, p, v, e in zip(JOINT_NAMES, pos, vel, eff, strict=True)
            ]
        )
        set_ns(msg.timestamp, t)
        out.append(msg)
    return out, times


def build_cases(sizes: Sizes, frames: list[np.ndarray], jpegs: list[bytes], rng: np.random.Generator) -> list[Case]:
    raw_bytes = [f.tobytes() for f in frames]
    raw_times = [T0_NS + i * CAMERA_PERIOD_NS for i in range(sizes.raw_frames)]
    jpeg_times = [T0_NS + i * CAMERA_PERIOD_NS for i in range(sizes.jpeg_frames)]
    joints, joint_times = joint_states(rng, sizes.joint_messages, T0_NS)
    return [
        Case(
            "(a) raw rgb",
            RGB_TOPIC,
            RawImage,
            [raw_image(raw_bytes[i % len(raw_bytes)], t) for i, t in enumerate(raw_times)],
            raw_times,
        ),
        Case(
            "(b) jpeg",
            JPEG_TOPIC,
            CompressedImage,
            [jpeg_image(jpegs[i % len(jpegs)], t) for i, t in enumerate(jpeg_times)],
            jpeg_times,
        ),
        Case("(c) joint states", JOINT_TOPIC, JointStates, joints, joint_times),
    ]


# --- writers ---------------------------------------------------------------------------------
class Scratch:
    """Unique file names in the scratch directory (episode ids may never repeat)."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self._n = 0

    def episode_id(self, stem: str) -> str:
        self._n += 1
        return f"bench-{stem}-{self._n}"

    def metadata(self, stem: str) -> EpisodeMetadata:
        return EpisodeMetadata(episode_id=self.episode_id(stem), task_id="bench", source="scripted")


def ours_write(case: Case, meta: EpisodeMetadata, directory: Path) -> tuple[float, Path]:
    topic, messages, times = case.topic, case.messages, case.times
    start = time.perf_counter()
    w = EpisodeWriter(directory, meta)
    write = w.write
    for msg, t in zip(messages, times, strict=True):
        write(topic, msg, log_time=t, publish_time=t)
    path = w.close("success")
    return time.perf_counter() - start, path


def ours_write_serialized(case: Case, meta: EpisodeMetadata, directory: Path) -> tuple[float, Path]:
    topic, type_name = case.topic, case.type_name
    start = time.perf_counter()
    w = EpisodeWriter(directory, meta)
    write = w.write_serialized
    for data, t in zip(case.serialized, case.times, strict=True):
        write(topic, type_name, data, log_time=t, publish_time=t)
    path = w.close("success")
    return time.perf_counter() - start, path


def _fsync_close(f: BinaryIO) -> None:
    f.flush()
    os.fsync(f.fileno())
    f.close()


def bare_write(case: Case, path: Path) -> float:
    topic = case.topic
    start = time.perf_counter()
    f = open(path, "wb")  # noqa: SIM115 - closed (after fsync) inside the timed region
    w = ProtobufWriter(f)
    write = w.write_message
    for msg, t in zip(case.messages, case.times, strict=True):
        write(topic, msg, log_time=t, publish_time=t)
    w.finish()
    _fsync_close(f)
    return time.perf_counter() - start


def bare_write_serialized(case: Case, path: Path) -> float:
    start = time.perf_counter()
    f = open(path, "wb")  # noqa: SIM115 - closed (after fsync) inside the timed region
    w = McapWriter(f)  # defaults: zstd, 1 MiB chunks, like mcap_protobuf's Writer
    w.start()
    schema_id = register_schema(w, case.message_type)
    channel_id = w.register_channel(case.topic, MessageEncoding.Protobuf, schema_id)
    add = w.add_message
    for data, t in zip(case.serialized, case.times, strict=True):
        add(channel_id=channel_id, log_time=t, data=data, publish_time=t)
    w.finish()
    _fsync_close(f)
    return time.perf_counter() - start


# --- readers ---------------------------------------------------------------------------------
def _check(what: str, got: int, want: int) -> None:
    if got != want:
        raise BenchmarkError(f"{what}: read back {got}, expected {want}")


def ours_read(case: Case, path: Path) -> float:
    start = time.perf_counter()
    r = EpisodeReader(path)
    n = 0
    last = None
    for m in r.messages([case.topic]):
        n += 1
        last = m.message
    r.close()
    elapsed = time.perf_counter() - start
    _check(f"EpisodeReader.messages {case.topic}", n, case.count)
    if not isinstance(last, case.message_type) or to_ns(last.timestamp) != case.times[-1]:
        raise BenchmarkError(f"EpisodeReader.messages {case.topic}: last message is wrong: {type(last).__name__}")
    return elapsed


def ours_read_raw(case: Case, path: Path) -> float:
    start = time.perf_counter()
    r = EpisodeReader(path)
    n = nbytes = 0
    for m in r.iter_raw([case.topic]):
        n += 1
        nbytes += len(m.data)
    r.close()
    elapsed = time.perf_counter() - start
    _check(f"EpisodeReader.iter_raw {case.topic}", n, case.count)
    _check(f"EpisodeReader.iter_raw {case.topic} (bytes)", nbytes, case.payload_bytes)
    return elapsed


def bare_read(case: Case, path: Path) -> float:
    start = time.perf_counter()
    n = 0
    last = None
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, _channel, _message, decoded in reader.iter_decoded_messages(topics=[case.topic]):
            n += 1
            last = decoded
    elapsed = time.perf_counter() - start
    _check(f"mcap iter_decoded_messages {case.topic}", n, case.count)
    if last is None or last.DESCRIPTOR.full_name != case.type_name:
        raise BenchmarkError(f"mcap iter_decoded_messages {case.topic}: last message is wrong")
    return elapsed


def bare_read_raw(case: Case, path: Path) -> float:
    start = time.perf_counter()
    n = nbytes = 0
    with open(path, "rb") as f:
        for _schema, _channel, message in make_reader(f).iter_messages(topics=[case.topic]):
            n += 1
            nbytes += len(message.data)
    elapsed = time.perf_counter() - start
    _check(f"mcap iter_messages {case.topic}", n, case.count)
    _check(f"mcap iter_messages {case.topic} (bytes)", nbytes, case.payload_bytes)
    return elapsed


# --- throughput ------------------------------------------------------------------------------
def _alternate(repeats: int) -> Iterator[tuple[str, ...]]:
    for rep in range(repeats):
        yield ("ours", "bare") if rep % 2 == 0 else ("bare", "ours")


def bench_case(case: Case, scratch: Scratch, repeats: int) -> list[Pair]:
    directory = scratch.directory
    slug = case.topic.replace("/", "_")
    results = []
    read_source: Path | None = None
    for op, ours_fn, bare_fn in (
        ("write", ours_write, bare_write),
        ("write_serialized", ours_write_serialized, bare_write_serialized),
    ):
        pair = Pair(op)
        for order in _alternate(repeats):
            for who in order:
                gc.collect()
                if who == "ours":
                    elapsed, path = ours_fn(case, scratch.metadata(slug), directory)
                    pair.ours_s = min(pair.ours_s, elapsed)
                    pair.ours_file = path.stat().st_size
                    if read_source is None:
                        read_source = path  # kept for the read benchmark
                    else:
                        path.unlink()
                else:
                    path = directory / f"{scratch.episode_id(slug)}-bare.mcap"
                    pair.bare_s = min(pair.bare_s, bare_fn(case, path))
                    pair.bare_file = path.stat().st_size
                    path.unlink()
        results.append(pair)
    assert read_source is not None
    for op, ours_fn, bare_fn in (("read decoded", ours_read, bare_read), ("read raw", ours_read_raw, bare_read_raw)):
        pair = Pair(op)
        pair.ours_file = pair.bare_file = read_source.stat().st_size
        for order in _alternate(repeats):
            for who in order:
                gc.collect()
                if who == "ours":
                    pair.ours_s = min(pair.ours_s, ours_fn(case, read_source))
                else:
                    pair.bare_s = min(pair.bare_s, bare_fn(case, read_source))
        results.append(pair)
    read_source.unlink()
    return results


# --- seeking ---------------------------------------------------------------------------------
@dataclass
class SeekFile:
    path: Path
    frames: int
    joint_messages: int
    write_s: float
    payload_bytes: int
    times: dict[str, list[int]]


def write_seek_file(
    scratch: Scratch, frames: list[np.ndarray], rng: np.random.Generator, target_bytes: int
) -> SeekFile:
    """Raw frames at 30 Hz with joint states at 100 Hz interleaved, until the file reaches the target size."""
    frame_msgs = [raw_image(f.tobytes(), 0) for f in frames]
    joint_pool, _ = joint_states(rng, 200, 0)
    times: dict[str, list[int]] = {RGB_TOPIC: [], JOINT_TOPIC: []}
    payload = 0
    i = k = 0
    start = time.perf_counter()
    w = EpisodeWriter(scratch.directory, scratch.metadata("seek"))
    max_frames = int(target_bytes / (0.05 * WIDTH * HEIGHT * 3)) + 10  # a bound in case sizes are misread
    while os.path.getsize(w.part_path) < target_bytes:
        if i >= max_frames:
            raise BenchmarkError(f"seek file stays at {os.path.getsize(w.part_path)} bytes after {i} frames")
        t_frame = T0_NS + i * CAMERA_PERIOD_NS
        while T0_NS + k * JOINT_PERIOD_NS <= t_frame:
            t = T0_NS + k * JOINT_PERIOD_NS
            msg = joint_pool[k % len(joint_pool)]
            set_ns(msg.timestamp, t)
            w.write(JOINT_TOPIC, msg, log_time=t, publish_time=t)
            payload += msg.ByteSize()
            times[JOINT_TOPIC].append(t)
            k += 1
        msg = frame_msgs[i % len(frame_msgs)]
        set_ns(msg.timestamp, t_frame)
        w.write(RGB_TOPIC, msg, log_time=t_frame, publish_time=t_frame)
        payload += msg.ByteSize()
        times[RGB_TOPIC].append(t_frame)
        i += 1
    path = w.close("success")
    return SeekFile(path, i, k, time.perf_counter() - start, payload, times)


@dataclass
class SeekResult:
    topic: str
    ours_ms: list[float]
    naive_ms: list[float]
    open_ms: float


def _expected(times: list[int], t: int) -> int:
    return times[bisect.bisect_right(times, t) - 1]


def bench_seeks(seek: SeekFile, topic: str, decode: Callable[[bytes], Message], n: int, n_naive: int) -> SeekResult:
    times = seek.times[topic]
    rng = np.random.default_rng(SEED + len(topic))
    queries = [int(q) for q in rng.integers(times[0], times[-1] + 1, size=n)]
    gc.collect()
    start = time.perf_counter()
    reader = EpisodeReader(seek.path)
    open_ms = (time.perf_counter() - start) * 1e3
    ours = []
    try:
        for q in queries:
            start = time.perf_counter()
            found = reader.latest_at(topic, q)
            ours.append((time.perf_counter() - start) * 1e3)
            want = _expected(times, q)
            if found is None or found.log_time != want:
                raise BenchmarkError(f"latest_at({topic}, {q}) = {found and found.log_time}, want {want}")
    finally:
        reader.close()
    naive = []
    with open(seek.path, "rb") as f:
        seeking = SeekingReader(f)
        seeking.get_summary()  # read once, as EpisodeReader does when opening
        gc.collect()
        for q in queries[:n_naive]:
            start = time.perf_counter()
            _schema, _channel, message = next(seeking.iter_messages(topics=[topic], ending_before=q + 1, reverse=True))
            decode(message.data)
            naive.append((time.perf_counter() - start) * 1e3)
            if message.log_time != _expected(times, q):
                raise BenchmarkError(f"naive seek ({topic}, {q}) = {message.log_time}, want {_expected(times, q)}")
    return SeekResult(topic, ours, naive, open_ms)


# --- report ----------------------------------------------------------------------------------
def _rate(count: int, seconds: float) -> str:
    return f"{count / seconds:,.0f}"


def _mbps(nbytes: int, seconds: float) -> str:
    return f"{nbytes / MB / seconds:,.1f}"


def throughput_table(results: list[tuple[Case, list[Pair]]], repeats: int) -> Table:
    table = Table(title=f"Throughput, best of {repeats} (ours and bare alternating, same data)", title_justify="left")
    table.add_column("case")
    table.add_column("operation")
    for name in ("msgs", "payload MB", "ours msg/s", "ours MB/s", "bare msg/s", "bare MB/s", "ours/bare"):
        table.add_column(name, justify="right")
    table.add_column("file MB ours / bare", justify="right")
    for case, pairs in results:
        for idx, p in enumerate(pairs):
            target = WRITER_TARGET if p.operation.startswith("write") else READER_TARGET
            style = "green" if p.ratio >= target else "red"
            writing = p.operation.startswith("write")
            files = f"{p.ours_file / MB:,.1f} / {p.bare_file / MB:,.1f}" if writing else "(ours)"
            table.add_row(
                case.label if idx == 0 else "",
                p.operation,
                f"{case.count:,}",
                f"{case.payload_bytes / MB:,.1f}",
                _rate(case.count, p.ours_s),
                _mbps(case.payload_bytes, p.ours_s),
                _rate(case.count, p.bare_s),
                _mbps(case.payload_bytes, p.bare_s),
                f"[{style}]{p.ratio:.2f}[/{style}]",
                files,
                end_section=idx == len(pairs) - 1,
            )
    return table


def seek_table(results: list[SeekResult]) -> Table:
    table = Table(title="Random seeks: latest_at(topic, t) at uniformly random t", title_justify="left")
    table.add_column("topic")
    table.add_column("method")
    for name in ("seeks", "median ms", "p95 ms", "max ms", "naive/ours (median)"):
        table.add_column(name, justify="right")
    for r in results:
        ours, naive = np.array(r.ours_ms), np.array(r.naive_ms)
        speedup = float(np.median(naive) / np.median(ours))
        table.add_row(
            r.topic,
            "EpisodeReader.latest_at",
            str(len(ours)),
            f"{np.median(ours):.2f}",
            f"{np.percentile(ours, 95):.2f}",
            f"{ours.max():.2f}",
            f"{speedup:.1f}x",
        )
        table.add_row(
            "",
            "naive SeekingReader reverse",
            str(len(naive)),
            f"{np.median(naive):.2f}",
            f"{np.percentile(naive, 95):.2f}",
            f"{naive.max():.2f}",
            "",
            end_section=True,
        )
    return table


def run(sizes: Sizes, directory: Path, console: Console) -> None:
    seek_gb = sizes.seek_gb
    free = shutil.disk_usage(directory).free
    need = max(MIN_FREE_GB, FREE_PER_SEEK_GB * seek_gb) * GB
    if free < need:
        raise SystemExit(
            f"error: {directory} has {free / GB:.1f} GB free; this benchmark needs {need / GB:.1f} GB "
            f"(a {seek_gb:g} GB seek file plus throughput files): free space or pass --dir elsewhere"
        )
    console.print(
        f"python {platform.python_version()}, mcap {version('mcap')}, mcap-protobuf-support "
        f"{version('mcap-protobuf-support')}, protobuf {version('protobuf')}, zstandard {version('zstandard')}, "
        f"{os.cpu_count()} CPUs, scratch {directory} ({free / GB:.0f} GB free)",
        highlight=False,
    )
    rng = np.random.default_rng(SEED)
    start = time.perf_counter()
    frames = make_frames(rng, POOL_FRAMES)
    jpegs = [encode_jpeg(f) for f in frames]
    cases = build_cases(sizes, frames, jpegs, rng)
    console.print(
        f"data: {POOL_FRAMES} distinct {WIDTH}x{HEIGHT} rgb8 frames cycled ({WIDTH * HEIGHT * 3:,} B raw, "
        f"JPEG q{JPEG_QUALITY} avg {np.mean([len(j) for j in jpegs]):,.0f} B), joint states "
        f"{np.mean([len(b) for b in cases[2].serialized]):,.0f} B each; built in {time.perf_counter() - start:.1f} s",
        highlight=False,
    )

    scratch = Scratch(directory)
    results = []
    for case in cases:
        start = time.perf_counter()
        results.append((case, bench_case(case, scratch, sizes.repeats)))
        console.print(f"  {case.label}: measured in {time.perf_counter() - start:.1f} s", highlight=False)
    console.print()
    console.print(throughput_table(results, sizes.repeats))
    console.print(
        "write: EpisodeWriter.write vs mcap_protobuf Writer.write_message; write_serialized: "
        "EpisodeWriter.write_serialized vs mcap Writer.add_message (same bytes); both include open, close and fsync.\n"
        "read decoded: EpisodeReader.messages vs make_reader().iter_decoded_messages (DecoderFactory); "
        "read raw: EpisodeReader.iter_raw vs make_reader().iter_messages; both read our file, open included.\n"
        "Our writer zstd-compresses raw images and states but stores JPEG (CompressedImage) chunks uncompressed on "
        "purpose (little gain, only CPU), the bare writer zstd-compresses all: that is why (b) can beat the bare "
        "writer. The bare JPEG file is smaller only because these synthetic frames share a static, noise-free "
        "background, so their JPEGs share bytes that zstd finds within a chunk.",
        highlight=False,
    )
    cases.clear()  # free the in-memory payloads before the big file
    gc.collect()

    target = int(seek_gb * GB)
    console.print(f"\nwriting a >= {seek_gb:g} GB seek episode with EpisodeWriter ...", highlight=False)
    seek = write_seek_file(scratch, frames, rng, target)
    size = seek.path.stat().st_size
    console.print(
        f"seek episode: {size / GB:.2f} GB on disk, {seek.frames:,} raw frames at 30 Hz + {seek.joint_messages:,} "
        f"joint states at 100 Hz ({(seek.times[RGB_TOPIC][-1] - T0_NS) / 1e9:.0f} s simulated), "
        f"{seek.payload_bytes / MB:,.0f} MB payload written in {seek.write_s:.1f} s "
        f"({seek.payload_bytes / MB / seek.write_s:,.0f} MB/s incl. fsync)",
        highlight=False,
    )
    seeks = [
        bench_seeks(seek, RGB_TOPIC, RawImage.FromString, sizes.seeks, sizes.naive_seeks),
        bench_seeks(seek, JOINT_TOPIC, JointStates.FromString, sizes.seeks, sizes.naive_seeks),
    ]
    seek.path.unlink()
    console.print()
    console.print(seek_table(seeks))
    console.print(
        f"EpisodeReader opened the {size / GB:.2f} GB file in {seeks[0].open_ms:.0f} ms (summary + chunk index). "
        "Both methods decode the message found; every answer was checked against the written times. "
        "The file is in the page cache (just written).",
        highlight=False,
    )

    console.print("\n[bold]Targets[/bold]")
    for case, pairs in results:
        name = case.label.split(" ", 1)[1]
        for p in pairs:
            kind, goal = ("writer", WRITER_TARGET) if p.operation.startswith("write") else ("reader", READER_TARGET)
            console.print(
                f"{kind} ratio ({name}, {p.operation}) {p.ratio:.2f} >= {goal}: {pass_mark(p.ratio >= goal)}",
                highlight=False,
            )
    for r in seeks:
        p95 = float(np.percentile(r.ours_ms, 95))
        console.print(
            f"latest_at p95 ({r.topic}, {size / GB:.2f} GB) {p95:.2f} ms <= {SEEK_TARGET_MS:g} ms: "
            f"{pass_mark(p95 <= SEEK_TARGET_MS)}",
            highlight=False,
        )


def main(argv: list[str] | None = None) -> int:
    parser = scratch_parser(__doc__, "small counts and a 0.1 GB seek file (< 30 s)")
    parser.add_argument("--seek-gb", type=float, default=None, help="seek episode size on disk in GB (default 1.0)")
    args = parser.parse_args(argv)
    sizes = QUICK if args.quick else FULL
    if args.seek_gb is not None:
        if args.seek_gb <= 0:
            parser.error("--seek-gb must be positive")
        sizes = replace(sizes, seek_gb=args.seek_gb)
    return run_in_scratch(functools.partial(run, sizes), "roboreel-log-io-", args.dir, args.keep)


if __name__ == "__main__":
    sys.exit(main())
