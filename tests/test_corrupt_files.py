"""Corrupt, truncated, foreign and duplicate files are named, never hidden (issue 14, faults 3 to 5).

Every test here damages real episodes the way a bad disk or a bad copy does: eight bytes flipped
inside one chunk (its CRC no longer matches), a file cut short, a zero-byte file, a file that is not
an MCAP at all, and two files with the same episode id.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
from rerun.chunk import RrdReader

from roboreel.cli.main import main as reel
from roboreel.learn.data.align import DatasetError, align_episode
from roboreel.learn.data.dataset import build_datasets
from roboreel.learn.data.spec import DatasetSpec
from roboreel.recorder.episode_writer import EpisodeWriter
from roboreel.recorder.synthetic import SyntheticSpec, write_synthetic_episode
from roboreel.replay import index, salvage
from roboreel.replay.check import check_episode
from roboreel.replay.episode_reader import EpisodeReadError
from roboreel.replay.recover import recover
from roboreel.replay.salvage import IndexCheck, check_file, data_crc_matches, intact_by_index
from roboreel.schemas import builders
from roboreel.schemas.command import Command
from roboreel.schemas.episode_meta import EpisodeMetadata
from roboreel.schemas.messages import JointStates, PoseInFrame
from tests.conftest import T0

ROOT = Path(__file__).resolve().parents[1]
MS = 1_000_000
STEPS = 40  # control steps of an episode (20 Hz), joint states at 100 Hz
SPEC = dict(obs_keys=("joint_pos", "ee_pos"), where="", val_fraction=0.0)


def write_episode(directory: Path, stem: str, episode_id: str | None = None) -> Path:
    """A small closed episode in many chunks (4 KiB each), so that one can be damaged in the middle."""
    meta = EpisodeMetadata(episode_id=episode_id or stem, task_id="known", robot="panda")
    staging = directory / f".{stem}"  # a copy under another name: written aside, then moved in
    staging.mkdir()
    writer = EpisodeWriter(staging, meta, chunk_size=4096)
    arm = [f"panda_joint{i}" for i in range(1, 8)]
    for i in range(STEPS * 5):
        stamp = T0 + i * 10 * MS
        joints = JointStates()
        for name in arm:
            joints.joints.add(name=name, position=float(i))
        writer.write("panda/joint_states", builders.stamped(joints, stamp), log_time=stamp)
        if i % 5 == 0:
            pose = PoseInFrame(frame_id="panda_link0")
            pose.pose.position.x, pose.pose.orientation.w = float(i), 1.0
            writer.write("panda/ee_pose", builders.stamped(pose, stamp), log_time=stamp)
            action = Command("ee_delta", np.array([i, 0, 0, 0, 0, 0.0]), 1.0).to_action(
                stamp=stamp + MS, obs_stamp=stamp, source="test"
            )
            writer.write("panda/action", action, log_time=stamp + MS)
    path = writer.close("success").rename(directory / f"{stem}.mcap")
    staging.rmdir()
    return path


def chunk_offsets(path: Path) -> list[tuple[int, int]]:
    """(start, end) byte offsets of every chunk record, in file order."""
    spans = []
    with open(path, "rb") as f:
        f.seek(8)
        start = 8
        for record in StreamReader(f, skip_magic=True, emit_chunks=True).records:
            if isinstance(record, Chunk):
                spans.append((start, f.tell()))
            start = f.tell()
    return spans


def flip(path: Path, at: int, n: int = 8) -> None:
    data = bytearray(path.read_bytes())
    for i in range(at, at + n):
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))


def corrupt_middle_chunk(path: Path) -> tuple[int, int]:
    """Flip 8 bytes inside the compressed data of the middle chunk; its (start, end)."""
    spans = chunk_offsets(path)
    start, end = spans[len(spans) // 2]
    flip(path, end - (end - start) // 3)
    return start, end


@pytest.fixture
def episodes(tmp_path) -> Path:
    directory = tmp_path / "episodes"
    directory.mkdir()
    for i in range(3):
        write_episode(directory, f"ep{i}")
    return directory


# --- fault 3: a corrupt episode passes the dataset tools ------------------------------------------


def test_ls_marks_a_file_with_a_bad_chunk_corrupt_and_caches_it(episodes, monkeypatch, capsys):
    assert len(chunk_offsets(episodes / "ep1.mcap")) >= 5
    start, _end = corrupt_middle_chunk(episodes / "ep1.mcap")
    frame = index.scan(episodes)
    row = frame.filter(frame["episode_id"] == "ep1").row(0, named=True)
    assert row["status"] == "corrupt"
    assert f"bytes {start}.." in row["error"] and "reel log check" in row["error"]
    assert set(frame.filter(frame["episode_id"] != "ep1")["status"]) == {"ok"}
    described = []
    real = index.describe_file
    monkeypatch.setattr(index, "describe_file", lambda p: described.append(p) or real(p))
    assert index.scan(episodes)["status"].to_list() == ["ok", "corrupt", "ok"]
    assert described == [], "the CRC verdict is cached by size and mtime"
    assert reel(["ls", str(episodes), "--where", "outcome = 'success'"]) == 0
    out = capsys.readouterr().out
    assert "corrupt" in out and "ep1.mcap" in out


def test_reading_a_corrupt_chunk_is_an_error_naming_the_file(episodes):
    path = episodes / "ep1.mcap"
    corrupt_middle_chunk(path)
    with pytest.raises(EpisodeReadError, match=r"ep1\.mcap.*reel log check"):
        align_episode(path, DatasetSpec(str(episodes), **SPEC))


def test_dataset_refuses_corrupt_files_and_skip_corrupt_builds_from_the_rest(episodes, tmp_path, caplog):
    corrupt_middle_chunk(episodes / "ep1.mcap")
    with pytest.raises(DatasetError, match=r"ep1\.mcap.*reel log check .*ep1\.mcap.*--skip-corrupt"):
        build_datasets(DatasetSpec(str(episodes), **SPEC), tmp_path / "cache")
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        train, _val, _stats = build_datasets(DatasetSpec(str(episodes), skip_corrupt=True, **SPEC), tmp_path / "cache")
    assert len(train.episodes) == 2
    skipped = [r.getMessage() for r in caplog.records if "ep1.mcap" in r.getMessage()]
    assert len(skipped) == 1 and "skipped" in skipped[0] and "corrupt" in skipped[0]


def test_reel_train_names_the_corrupt_file_and_skip_corrupt_trains_on_the_rest(episodes, tmp_path, capsys, caplog):
    corrupt_middle_chunk(episodes / "ep1.mcap")
    out = tmp_path / "run"
    train = ["train", "--config", str(ROOT / "learn/configs/bc_rnn_lowdim.yaml"), "--set", f"data={episodes}",
             "--set", "data.where=", "--set", "data.obs_keys=[joint_pos, ee_pos]", "--set", "data.val_fraction=0",
             "--set", "model.rnn_hidden=8", "--set", "model.head=deterministic", "--set", "optim.steps=2",
             "--set", "optim.batch_size=8", "--set", "data.history=2", "--set", f"cache={tmp_path / 'cache'}",
             "--set", f"out={out}", "--set", "checkpoint_every=2"]  # fmt: skip
    assert reel(train) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "DecodeError" not in err
    assert "ep1.mcap" in err and "reel log check" in err and "--skip-corrupt" in err
    caplog.clear()
    assert reel([*train, "--skip-corrupt"]) == 0
    (skipped,) = [r.getMessage() for r in caplog.records if "ep1.mcap" in r.getMessage()]  # on stderr, unconfigured
    assert skipped.startswith("skipped ") and "corrupt" in skipped
    assert (out / "config.json").exists()


def test_only_a_file_its_own_index_vouches_for_skips_the_whole_read(episodes, tmp_path):
    """``reel view``'s fast path: an intact file passes on its summary and chunk CRCs alone; a flipped chunk, or a
    file cut in its summary, does not, and gets the full salvage read that says what is wrong."""
    path = episodes / "ep0.mcap"
    with open(path, "rb") as f:
        assert intact_by_index(f)
    flipped = tmp_path / "flipped.mcap"
    shutil.copy(path, flipped)
    corrupt_middle_chunk(flipped)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:-100])
    for damaged in (flipped, cut):
        with open(damaged, "rb") as f:
            assert not intact_by_index(f), damaged.name
    with open(flipped, "rb") as f:
        assert check_file(f).end.bad_chunks


def test_a_files_chunks_are_checked_by_stretches_of_time_each_waiting_only_for_its_own(episodes, tmp_path):
    """``reel view`` imports a stretch of a file once the chunks holding its messages are checked, while later
    stretches are still being checked: a chunk damaged late fails its own stretch, not the ones before it."""
    path = tmp_path / "late.mcap"
    shutil.copy(episodes / "ep0.mcap", path)
    spans = chunk_offsets(path)
    start, end = spans[len(spans) * 7 // 8]
    flip(path, end - (end - start) // 3)
    with open(path, "rb") as f:
        check = IndexCheck.by_index(f, stretches=4)
        assert check is not None, "the summary is intact: the file is checked by its index"
        with check:
            verdicts = [segment.intact() for segment in check.segments]
    assert len(verdicts) == 4 and verdicts[:2] == [True, True] and not verdicts[-1], verdicts
    (first, *_, last) = check.segments
    assert first.start_ns is None and last.end_ns is None, "the stretches cover all of the file's times"


def test_an_intact_episode_is_checked_by_its_data_crc_without_decompressing_a_chunk(episodes, tmp_path, monkeypatch):
    """Our writers keep the data section's CRC: one pass of zlib vouches for every chunk at once, and only when it
    fails are the chunks decompressed one by one to say which is damaged."""
    decompressed = []
    real = salvage._chunk_at
    monkeypatch.setattr(salvage, "_chunk_at", lambda *args: decompressed.append(args) or real(*args))
    path = episodes / "ep0.mcap"
    with open(path, "rb") as f:
        assert data_crc_matches(f) is True
        check = IndexCheck.by_index(f, stretches=4)
        with check:
            assert check.intact() and not check.damaged_between_chunks()
    assert decompressed == []
    flipped = tmp_path / "flipped.mcap"
    shutil.copy(path, flipped)
    corrupt_middle_chunk(flipped)
    with open(flipped, "rb") as f:
        assert data_crc_matches(f) is False
        check = IndexCheck.by_index(f, stretches=4)
        with check:
            assert not check.intact()
            # intact() stops at the first damaged stretch, and closing cancels the checks not yet begun: wait for all
            verdicts = {chunk for segment in check.segments for chunk in segment.checks}
            assert sum(not verdict.result() for verdict in verdicts) == 1
    assert len(decompressed) == len(chunk_offsets(flipped))


def joint_state_times(rrd: Path) -> list[int]:
    """The log times of the joint states a view recording holds, sorted."""
    shown = []
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path == "/panda/joint_states" and not chunk.is_static:
            shown += chunk.to_record_batch().column("message_log_time").cast(pa.int64()).to_pylist()
    return sorted(shown)


def test_damage_between_the_chunks_is_named_and_every_message_is_still_shown(episodes, tmp_path, capsys):
    """A flipped byte in a message index (beside a chunk, not in it) fails only the data section's CRC: the check
    names it, the view shows every message and exits 1, and recovery rewrites a sound file."""
    path = tmp_path / "index.mcap"
    shutil.copy(episodes / "ep0.mcap", path)
    _start, end = chunk_offsets(path)[1]
    flip(path, end + 1 + 8 + 2 + 4 + 3, n=2)  # a message index's first timestamp (opcode, length, channel, count)
    problems = [p for p in check_episode(path) if p.severity == "error"]
    assert [p.where for p in problems] == ["data section"], problems
    assert "reel log recover" in problems[0].fix
    out = tmp_path / "index.rrd"
    assert reel(["view", str(path), "-o", str(out)]) == 1
    assert "outside every chunk" in " ".join(capsys.readouterr().out.split())
    assert len(joint_state_times(out)) == STEPS * 5
    assert reel(["log", "recover", str(path), "-o", str(tmp_path / "fixed.mcap")]) == 0
    assert [p for p in check_episode(tmp_path / "fixed.mcap") if p.severity == "error"] == []


def test_a_chunk_damaged_late_is_shown_around_once_and_named(episodes, tmp_path, capsys):
    """The stretches before the damage come from the file, the rest from a recovered copy of its intact chunks:
    every readable joint state is in the view exactly once."""
    path = tmp_path / "late.mcap"
    shutil.copy(episodes / "ep0.mcap", path)
    spans = chunk_offsets(path)
    start, end = spans[len(spans) * 3 // 4]
    flip(path, end - (end - start) // 3)
    out = tmp_path / "late.rrd"
    assert reel(["view", str(path), "-o", str(out)]) == 1
    assert f"bytes {start}.." in " ".join(capsys.readouterr().out.split())
    readable = recover(path, tmp_path / "readable.mcap").output
    with open(readable, "rb") as f:
        expected = sorted(m.log_time for _, _, m in make_reader(f).iter_messages(topics=["panda/joint_states"]))
    assert 0 < len(expected) < STEPS * 5, "the damaged chunk held joint states, the others are readable"
    assert joint_state_times(out) == expected


def test_view_shows_what_is_readable_names_the_bad_chunk_and_exits_1(episodes, tmp_path, capsys):
    path = episodes / "ep1.mcap"
    start, _end = corrupt_middle_chunk(path)
    out = tmp_path / "ep1.rrd"
    assert reel(["view", str(path), "-o", str(out)]) == 1
    printed = capsys.readouterr().out
    assert f"bytes {start}.." in " ".join(printed.split()), printed
    assert out.exists() and out.stat().st_size > 0


def test_a_failing_view_leaves_no_output_file(tmp_path, capsys):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"this is not an mcap file")
    out = tmp_path / "junk.rrd"
    assert reel(["view", str(junk), "-o", str(out)]) == 2
    assert "not an MCAP file" in capsys.readouterr().err
    assert not out.exists()


def test_duplicate_episode_ids_are_flagged_by_ls_and_refused_by_the_dataset(episodes, tmp_path, capsys):
    write_episode(episodes, "copy-a", episode_id="ep0")
    write_episode(episodes, "copy-b", episode_id="ep0")
    assert reel(["ls", str(episodes)]) == 0
    out = " ".join(capsys.readouterr().out.split())
    for name in ("ep0.mcap", "copy-a.mcap", "copy-b.mcap"):
        assert name in out
    assert out.count("duplicate") >= 3
    with pytest.raises(DatasetError, match=r"ep0.*copy-a\.mcap.*copy-b\.mcap.*ep0\.mcap|ep0.*ep0\.mcap.*copy"):
        build_datasets(DatasetSpec(str(episodes), **SPEC), tmp_path / "cache")


# --- fault 5: hints say what happened ------------------------------------------------------------


@pytest.mark.parametrize("lane", ["zstd", "uncompressed"])
def test_a_crc_failure_is_one_row_not_a_row_per_topic(episodes, lane):
    path = episodes / "ep1.mcap"
    if lane == "zstd":
        start, _end = corrupt_middle_chunk(path)
    else:  # JPEG frames are stored uncompressed: flipped bytes there still parse, and only the CRC tells
        path = write_synthetic_episode(episodes, "camera", SyntheticSpec(duration_s=1.0, image_size=32), start_ns=T0)
        with open(path, "rb") as f:
            f.seek(8)
            chunks = [r for r in StreamReader(f, skip_magic=True, emit_chunks=True).records if isinstance(r, Chunk)]
        (uncompressed,) = [i for i, c in enumerate(chunks) if not c.compression]
        start, end = chunk_offsets(path)[uncompressed]
        flip(path, (start + end) // 2)
    problems = [p for p in check_episode(path) if p.severity == "error"]
    assert len(problems) == 1, problems
    assert "damaged bytes" in problems[0].what and f"bytes {start}.." in problems[0].where
    assert lane == "zstd" or "CRC" in problems[0].what
    assert "reel log recover" in problems[0].fix
    assert not any("writer and the schema" in p.fix for p in check_episode(path))


def test_a_truncated_file_says_it_was_cut(episodes):
    path = episodes / "ep1.mcap"
    data = path.read_bytes()
    cut = episodes / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    problems = [p for p in check_episode(cut) if p.severity == "error"]
    assert any("cut" in p.what or "ends inside" in p.what for p in problems), problems
    assert not any("CRC" in p.what for p in problems)
    assert all("recover" in p.fix for p in problems)


def _without_read_permission(command: list[str]) -> list[str]:
    """``command`` run without the right to read others' files: as root, dropping the capabilities that bypass
    file modes (a real EACCES, as a user who may not read the dataset gets)."""
    if os.geteuid() != 0:
        return command
    caps = "-dac_override,-dac_read_search"
    return ["setpriv", f"--inh-caps={caps}", f"--bounding-set={caps}", *command]


@pytest.mark.skipif(shutil.which("setpriv") is None and os.geteuid() == 0, reason="needs setpriv to drop root's rights")
def test_permission_denied_is_not_called_a_non_mcap_file(episodes):
    path = episodes / "ep1.mcap"
    path.chmod(0o000)
    result = subprocess.run(
        _without_read_permission([sys.executable, "-m", "roboreel.cli.main", "log", "check", str(path)]),
        capture_output=True,
        text=True,
    )
    text = " ".join((result.stdout + result.stderr).split())
    assert result.returncode == 1, text
    assert "permission denied" in text.lower() and "not an MCAP" not in text
    assert "chmod" in text


# --- acceptance 4: a folder of every kind of bad file --------------------------------------------------------------


@pytest.fixture
def hostile_dir(tmp_path) -> tuple[Path, dict[str, Path]]:
    """Good episodes beside a truncated, a corrupt, an empty, a foreign MCAP, a non-MCAP and a duplicate-id file."""
    from mcap.writer import Writer

    directory = tmp_path / "hostile"
    directory.mkdir()
    for name in ("good0", "good1", "truncated", "corrupt"):
        write_episode(directory, name)
    write_episode(directory, "copy", episode_id="good0")
    data = (directory / "truncated.mcap").read_bytes()
    (directory / "truncated.mcap").write_bytes(data[: len(data) * 2 // 3])
    corrupt_middle_chunk(directory / "corrupt.mcap")
    (directory / "empty.mcap").write_bytes(b"")
    (directory / "notes.mcap").write_text("meeting notes, saved with the wrong extension\n")
    with open(directory / "foreign.mcap", "wb") as f:
        writer = Writer(f)
        writer.start()
        channel = writer.register_channel("/odom", "json", writer.register_schema("Odometry", "jsonschema", b"{}"))
        writer.add_message(channel, T0, b'{"x": 1}', T0)
        writer.finish()
    names = ("truncated", "corrupt", "empty", "notes", "foreign", "copy", "good0")
    return directory, {name: directory / f"{name}.mcap" for name in names}


def _lines_naming(text: str, path: Path) -> list[str]:
    return [line for line in text.splitlines() if str(path) in line]


def test_every_bad_file_of_a_folder_gets_one_line_from_ls_the_dataset_and_view(hostile_dir, tmp_path, capsys, caplog):
    directory, bad = hostile_dir
    assert reel(["ls", str(directory)]) == 0
    out = capsys.readouterr()
    assert "Traceback" not in out.out + out.err
    for name, path in bad.items():
        assert len(_lines_naming(out.out, path)) == 1, (name, out.out)
    status = dict(zip(index.scan(directory)["episode_id"], index.scan(directory)["status"], strict=True))
    assert status["corrupt"] == "corrupt" and status["truncated"] == "incomplete" and status["good1"] == "ok"

    caplog.clear()
    with caplog.at_level(logging.WARNING), pytest.raises(DatasetError) as refused:
        build_datasets(DatasetSpec(str(directory), **SPEC), tmp_path / "cache")
    logged = "\n".join(r.getMessage() for r in caplog.records)
    for name, path in bad.items():
        assert len(_lines_naming(logged, path)) == 1, (name, logged)
    assert "good1.mcap" not in logged
    for name in ("corrupt", "empty", "notes", "copy", "good0"):
        assert str(bad[name]) in str(refused.value)

    rrd = tmp_path / "all.rrd"
    assert reel(["view", *map(str, sorted(directory.glob("*.mcap"))), "-o", str(rrd)]) == 1
    out = capsys.readouterr()
    assert "Traceback" not in out.out + out.err
    for name in ("truncated", "corrupt", "empty", "notes"):  # what view cannot show whole; the rest it shows
        assert len(_lines_naming(out.out, bad[name])) == 1, (name, out.out)
    assert rrd.exists()
