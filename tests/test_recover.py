"""Crash safety: a writer killed with SIGKILL loses at most the last second; recovery keeps the rest."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections import Counter

import pytest
from mcap.records import Message
from mcap.stream_reader import StreamReader, breakup_chunk

from roboreel.replay.check import check_episode
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.recover import RecoveryError, recover
from tests.test_corrupt_files import chunk_offsets, flip, write_episode

TIME_BOUND_NS = 1_000_000_000  # ARCHITECTURE.md section 4: at most about one second at risk


def test_sigkill_mid_episode_loses_nothing_older_than_the_time_bound(tmp_path):
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "roboreel.recorder.synthetic",
            "--out",
            str(tmp_path),
            "--episodes",
            "1",
            "--duration",
            "60",
            "--realtime",
            "--image-size",
            "48",
            "--prefix",
            "killed",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    written: list[tuple[int, str]] = []

    def collect() -> None:
        for line in proc.stdout:  # "<log_time> <topic>" after each completed write
            log_time, topic = line.split()
            written.append((int(log_time), topic))

    reader = threading.Thread(target=collect, daemon=True)
    reader.start()
    deadline = time.monotonic() + 30
    while (not written or written[-1][0] - written[0][0] < 3.5e9) and time.monotonic() < deadline:
        time.sleep(0.05)
    kill_ns = time.time_ns()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    reader.join(timeout=5)
    part = tmp_path / "killed-000.mcap.part"
    assert part.exists() and not (tmp_path / "killed-000.mcap").exists()
    assert len(written) > 1000

    report = recover(part)
    assert not report.was_complete
    with EpisodeReader(report.output) as r:
        kept = Counter((m.log_time, m.topic) for m in r.iter_raw())
        assert r.metadata.extra["recovered"] == "true" and r.metadata.outcome == "unknown"
        assert r.metadata.episode_id == "killed-000"
    old_enough = [w for w in written if w[0] < kill_ns - TIME_BOUND_NS]
    missing = [w for w in old_enough if w not in kept]
    assert not missing, f"{len(missing)} messages older than 1 s lost, first {missing[:3]}"
    assert report.kept_messages == sum(kept.values()) >= len(old_enough)
    assert report.kept_messages <= len(written) + 1  # + episode/info; nothing invented
    assert check_episode(report.output) == [] or all(p.severity == "warning" for p in check_episode(report.output))


def test_recovery_of_cut_files_keeps_whole_chunks(synthetic_dir):
    data = (synthetic_dir / "ep-0.mcap").read_bytes()
    with EpisodeReader(synthetic_dir / "ep-0.mcap") as r:
        total = r.message_count
    previous = 0
    for fraction in (0.5, 0.8, 0.999):
        part = synthetic_dir / f"cut{fraction}.mcap.part"
        part.write_bytes(data[: int(len(data) * fraction)])
        try:
            report = recover(part)
        except RecoveryError as exc:
            assert "nothing can be recovered" in str(exc)
            continue
        assert previous <= report.kept_messages <= total
        # A cut in the summary section loses no data: the data section ended cleanly.
        assert report.lost_bytes > 0 or (report.was_complete and report.kept_messages == total)
        assert report.summary().startswith(str(part))
        previous = report.kept_messages
        with EpisodeReader(report.output) as r:
            assert r.indexed and r.message_count == report.kept_messages
            assert r.metadata.episode_id == "ep-0"
        assert part.read_bytes() == data[: int(len(data) * fraction)], "the .part file is left untouched"
    assert previous > 0


def test_recovering_a_complete_file_keeps_everything(synthetic_dir, tmp_path):
    out = tmp_path / "copy.mcap"
    report = recover(synthetic_dir / "ep-1.mcap", out)
    assert report.was_complete and report.lost_bytes == 0
    with EpisodeReader(synthetic_dir / "ep-1.mcap") as a, EpisodeReader(out) as b:
        assert list(a.iter_raw()) == list(b.iter_raw())
        assert a.metadata == b.metadata
        assert a.attachments() == b.attachments()


def test_recovery_refuses_to_overwrite_and_rejects_garbage(synthetic_dir, tmp_path):
    with pytest.raises(RecoveryError, match="already exists"):
        recover(synthetic_dir / "ep-1.mcap", synthetic_dir / "ep-2.mcap")
    junk = tmp_path / "junk.mcap.part"
    junk.write_bytes(b"this is not an mcap file at all")
    with pytest.raises(RecoveryError, match="bad magic"):
        recover(junk)
    assert not (tmp_path / "junk.mcap").exists()


# --- damage anywhere: every intact chunk is kept, and the loss is exact (issue 14, fault 4) ------------------------


def _messages_of_chunk(path, span) -> list[tuple[int, int]]:
    """(log_time, channel) of every message inside the chunk record at ``span``, read before it is damaged."""
    with open(path, "rb") as f:
        f.seek(span[0])
        chunk = next(StreamReader(f, skip_magic=True, emit_chunks=True).records)
    return [(m.log_time, m.channel_id) for m in breakup_chunk(chunk) if isinstance(m, Message)]


def _raw(path) -> Counter:
    with EpisodeReader(path) as r:
        return Counter((m.topic, m.log_time, m.data) for m in r.iter_raw())


@pytest.mark.parametrize("which", ["first", "middle"])
def test_a_damaged_chunk_costs_that_chunk_only_and_the_loss_is_exact(tmp_path, which):
    path = write_episode(tmp_path, "ep")
    before = _raw(path)
    spans = chunk_offsets(path)
    span = spans[0] if which == "first" else spans[len(spans) // 2]
    in_chunk = _messages_of_chunk(path, span)
    flip(path, span[1] - (span[1] - span[0]) // 3)

    report = recover(path, tmp_path / "fixed.mcap")
    after = _raw(report.output)
    assert sum(before.values()) - sum(after.values()) == len(in_chunk) > 0
    assert not after - before, "nothing invented"
    assert report.lost_messages == len(in_chunk) and report.lost_exact
    assert report.kept_messages == sum(after.values())
    assert [b.offset for b in report.skipped] == [span[0]]
    assert report.chunks == len(spans) - 1
    assert f"exactly {len(in_chunk)} messages" in report.summary() and f"bytes {span[0]}.." in report.summary()
    with EpisodeReader(report.output) as r:
        assert r.indexed
        assert r.metadata.outcome == "success", "the closing record is kept"
        assert r.metadata.extra["recovered"] == "true" and r.metadata.extra["lost_messages"] == str(len(in_chunk))
        assert "episode/outcome" in {t.topic for t in r.topics()}
    assert check_episode(report.output) == [] or all(p.severity == "warning" for p in check_episode(report.output))


def test_a_damaged_summary_section_loses_nothing(tmp_path):
    path = write_episode(tmp_path, "ep")
    before = _raw(path)
    with open(path, "rb") as f:
        f.seek(-(8 + 29), 2)  # the footer: opcode, length, summary start, ...
        summary_start = int.from_bytes(f.read(29)[9:17], "little")
    flip(path, summary_start + 40)
    report = recover(path, tmp_path / "fixed.mcap")
    assert report.was_complete and report.lost_messages == 0 and report.summary_rebuilt
    assert "rebuilt" in report.summary()
    assert _raw(report.output) == before


def test_a_part_cut_between_two_records_says_nothing_was_cut(tmp_path):
    path = write_episode(tmp_path, "ep")
    spans = chunk_offsets(path)
    part = tmp_path / "cut.mcap.part"
    end_of_index = spans[3][0]  # the start of chunk 3: chunks 0-2 and their message indexes are whole
    part.write_bytes(path.read_bytes()[:end_of_index])
    report = recover(part)
    assert report.lost_bytes == 0 and report.cut_bytes == 0
    text = report.summary()
    assert "lost the last 0 bytes" not in text and "ends inside a record" not in text
    assert "nothing was cut" in text
