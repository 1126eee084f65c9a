"""Episode writer and reader: every message type round-trips, chunks are bounded and compressed per lane,
random access and table exports answer from the file, and bad input fails loudly without losing episodes."""

from __future__ import annotations

import hashlib
import io
import subprocess
import time

import numpy as np
import polars as pl
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from roboreel.recorder import episode_writer
from roboreel.recorder.episode_writer import EpisodeWriteError, EpisodeWriter
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.recover import recover
from roboreel.schemas import codec
from roboreel.schemas.episode_meta import EpisodeMetadata
from roboreel.schemas.mcap_io import add_messages
from roboreel.schemas.messages import Action, JointStates
from roboreel.schemas.registry import TopicTypeError, UnknownTopicError
from tests.conftest import T0


def _meta(episode_id: str = "ep", **kw) -> EpisodeMetadata:
    return EpisodeMetadata(episode_id=episode_id, task_id="pick_place_cube", source="scripted", created_ns=T0, **kw)


def test_every_message_type_round_trips(tmp_path, samples):
    with EpisodeWriter(tmp_path, _meta()) as w:
        for i, (topic, msg) in enumerate(samples.items()):
            w.write(topic, msg, log_time=T0 + i)
    with EpisodeReader(tmp_path / "ep.mcap") as r:
        got = {m.topic: m for m in r.messages()}
        for i, (topic, msg) in enumerate(samples.items()):
            assert got[topic].message == msg, topic
            assert type(got[topic].message) is type(msg)
            assert got[topic].log_time == T0 + i
            stamp = codec.message_time_ns(msg)
            assert got[topic].publish_time == (stamp or T0 + i), "publish_time is the capture timestamp"
        assert r.metadata == _meta().with_outcome("unknown")


def test_close_writes_outcome_metadata_and_renames(tmp_path):
    w = EpisodeWriter(tmp_path, _meta())
    assert w.part_path.exists() and not w.path.exists()
    w.write("panda/action", Action(space="ee_delta", values=[0] * 6), log_time=T0)
    path = w.close("success", reason="goal reached", dropped={"panda/joint_states": 3})
    assert path == tmp_path / "ep.mcap" and path.exists() and not w.part_path.exists()
    with EpisodeReader(path) as r:
        assert r.metadata.outcome == "success"
        outcome = next(r.messages("episode/outcome")).message
        assert outcome.reason == "goal reached" and outcome.dropped["panda/joint_states"] == 3
        assert r.is_episode


def test_attachments_are_stored(tmp_path):
    with EpisodeWriter(tmp_path, _meta()) as w:
        w.attach("model.xml", b"<mujoco model='panda'/>", "application/xml")
        w.attach("task.yaml", b"goal: On(cube, plate)", "application/yaml")
    with EpisodeReader(tmp_path / "ep.mcap") as r:
        assert r.attachments() == {
            "model.xml": ("application/xml", b"<mujoco model='panda'/>"),
            "task.yaml": ("application/yaml", b"goal: On(cube, plate)"),
        }


def test_wrong_type_and_unknown_topic_are_refused(tmp_path):
    with EpisodeWriter(tmp_path, _meta()) as w:
        with pytest.raises(TopicTypeError, match=r"foxglove\.JointStates.*roboreel\.Action"):
            w.write("panda/joint_states", Action())
        w.write("panda/joint_states", JointStates(), log_time=T0)
        with pytest.raises(TopicTypeError):
            w.write_serialized("panda/joint_states", "roboreel.Action", b"")
        with pytest.raises(UnknownTopicError):
            w.write("no/such/topic", JointStates())


def test_serialized_writes_are_stored_byte_for_byte(tmp_path, samples):
    data = samples["panda/joint_states"].SerializeToString()
    with EpisodeWriter(tmp_path, _meta()) as w:
        w.write_serialized("panda/joint_states", "foxglove.JointStates", data, log_time=T0, publish_time=T0 - 7)
    with EpisodeReader(tmp_path / "ep.mcap") as r:
        raw = next(r.iter_raw("panda/joint_states"))
        assert raw.data == data and raw.publish_time == T0 - 7 and raw.type_name == "foxglove.JointStates"


def test_lanes_keep_states_images_and_jpegs_in_separate_chunks(tmp_path, samples):
    jpeg, raw = "panda/cameras/agentview/rgb/compressed", "panda/cameras/agentview/rgb"
    with EpisodeWriter(tmp_path, _meta(), chunk_size=4096) as w:
        for i in range(50):
            for topic in (jpeg, raw, "panda/joint_states", "panda/action"):
                w.write(topic, samples[topic], log_time=T0 + i)
    with open(tmp_path / "ep.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    topic_of = {c.id: c.topic for c in summary.channels.values()}
    kinds = set()
    for chunk in summary.chunk_indexes:
        topics = frozenset(topic_of[c] for c in chunk.message_index_offsets)
        if chunk.chunk_start_offset > summary.chunk_indexes[4].chunk_start_offset:  # past the schema records
            assert chunk.uncompressed_size <= 4096, "chunk_size bounds the chunks"
        if jpeg in topics:
            assert (chunk.compression, topics) == ("", {jpeg}), "JPEG frames are stored as they are"
        elif raw in topics:
            assert (chunk.compression, topics) == ("zstd", {raw}), "raw frames never share chunks with states"
        else:
            assert chunk.compression == "zstd" and raw not in topics
        kinds.add(topics)
    assert len(summary.chunk_indexes) > 3 and len(kinds) >= 3


def test_time_bound_flushes_without_new_messages(tmp_path, samples):
    """A chunk reaches the disk within chunk_seconds even when the stream goes quiet."""
    w = EpisodeWriter(tmp_path, _meta(), chunk_seconds=0.3)
    w.write("panda/joint_states", samples["panda/joint_states"], log_time=T0)
    size_before = w.part_path.stat().st_size
    time.sleep(0.6)
    with EpisodeReader(w.part_path) as r:  # read while the writer still runs
        assert not r.indexed
        assert [m.topic for m in r.messages()] == ["episode/info", "panda/joint_states"]
    assert w.part_path.stat().st_size > size_before
    w.close("success")


def test_time_window_and_latest_at(tmp_path):
    with EpisodeWriter(tmp_path, _meta(), chunk_size=2000) as w:
        for i in range(300):
            js = JointStates(joints=[{"name": "j", "position": float(i)}])
            w.write("panda/joint_states", js, log_time=T0 + i * 10)
            if i % 3 == 0:
                w.write("panda/action", Action(space="ee_delta", values=[i] * 6), log_time=T0 + i * 10 + 1)
    with EpisodeReader(tmp_path / "ep.mcap") as r:
        window = [m.message.joints[0].position for m in r.messages("panda/joint_states", T0 + 100, T0 + 200)]
        assert window == [float(i) for i in range(10, 20)]
        assert len(r._by_channel) >= 2 and len(r.summary.chunk_indexes) > 5
        for t, expected in [(T0 + 2995, 299), (T0 + 1234, 123), (T0, 0), (T0 + 10**9, 299)]:
            assert r.latest_at("panda/joint_states", t).message.joints[0].position == expected
        assert r.latest_at("panda/joint_states", T0 - 1) is None
        assert r.latest_at("panda/action", T0 + 10).message.values[0] == 0  # written at T0+1
        assert r.latest_at("panda/action", T0 + 31).message.values[0] == 3
        topics = {t.topic: t for t in r.topics()}
        js = topics["panda/joint_states"]
        assert (js.count, js.start_ns, js.end_ns) == (300, T0, T0 + 2990)
        assert js.rate_hz == pytest.approx(1e8, rel=1e-6)


def test_low_dimensional_topics_export_as_polars(tmp_path, samples):
    with EpisodeWriter(tmp_path, _meta()) as w:
        for i in range(5):
            for topic in (
                "panda/joint_states",
                "panda/ee_pose",
                "panda/action",
                "panda/task_status",
                "panda/object_states",
                "panda/sim_state",
                "teleop/command",
                "panda/policy_output",
                "panda/tf",
            ):
                w.write(topic, samples[topic], log_time=T0 + i)
    with EpisodeReader(tmp_path / "ep.mcap") as r:
        joints = r.to_polars("panda/joint_states")
        assert joints.height == 5 and joints["panda_joint3.position"][0] == pytest.approx(0.3)
        action = r.to_polars("panda/action")
        assert action["values"].dtype == pl.Array(pl.Float64, 6)
        np.testing.assert_allclose(action["values"].to_numpy()[0], [0.01, -0.02, 0.03, 0.0, 0.1, -0.1])
        assert action["obs_stamp"][0] == T0 - 5
        assert r.to_polars("panda/task_status")["On(cube_1, plate_1)"].to_list() == [True] * 5
        assert r.to_polars("panda/object_states")["cube_1.z"][0] == pytest.approx(0.02)
        assert r.to_polars("panda/ee_pose")["x"][0] == pytest.approx(0.4)
        sim = r.to_polars("panda/sim_state")
        assert sim["qpos"].dtype == pl.Array(pl.Float64, 16) and sim["time"][0] == 1.25
        assert r.to_polars("teleop/command")["wz"][0] == pytest.approx(-0.3)
        assert r.to_polars("panda/policy_output")["skill_index"][0] == 2
        assert r.to_polars("panda/tf")["world->panda_link0.x"][0] == pytest.approx(0.1)
        with pytest.raises(KeyError, match="has no topic"):
            r.to_polars("panda/nothing")


def test_images_are_refused_by_table_export(tmp_path, samples):
    with EpisodeWriter(tmp_path, _meta()) as w:
        w.write("panda/cameras/agentview/rgb", samples["panda/cameras/agentview/rgb"], log_time=T0)
    with EpisodeReader(tmp_path / "ep.mcap") as r, pytest.raises(ValueError, match="not low-dimensional"):
        r.to_polars("panda/cameras/agentview/rgb")


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_disk_full_is_a_clear_error_and_earlier_episodes_are_untouched(tmp_path, samples, monkeypatch):
    with EpisodeWriter(tmp_path, _meta("before")) as w:
        w.write("panda/joint_states", samples["panda/joint_states"], log_time=T0)
    before = _digest(tmp_path / "before.mcap")

    # The new episode's bytes go to /dev/full: every write fails with ENOSPC, as on a full disk.
    def open_dev_full(path, mode="r", *args, **kwargs):
        return open("/dev/full", "wb") if str(path).endswith("full.mcap.part") else open(path, mode, *args, **kwargs)

    monkeypatch.setattr(episode_writer, "open", open_dev_full, raising=False)
    with pytest.raises(EpisodeWriteError, match="disk is full") as err:
        EpisodeWriter(tmp_path, _meta("full"))
    assert "full.mcap.part" in str(err.value) and "--out" in str(err.value)
    assert _digest(tmp_path / "before.mcap") == before


@pytest.fixture
def small_disk(tmp_path):
    """A real 256 KiB file system (tmpfs; the tests run as root, as CI does)."""
    mount_point = tmp_path / "disk"
    mount_point.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount_point)], capture_output=True, text=True
    )
    assert done.returncode == 0, f"cannot mount a test tmpfs: {done.stderr}"
    yield mount_point
    subprocess.run(["umount", "-l", str(mount_point)], check=True)


def test_disk_filling_up_mid_episode_keeps_what_was_flushed(small_disk, samples):
    with EpisodeWriter(small_disk, _meta("first")) as w:
        w.write("panda/joint_states", samples["panda/joint_states"], log_time=T0)
    before = _digest(small_disk / "first.mcap")
    payload = np.random.default_rng(0).bytes(20_000)  # incompressible, fills the disk fast
    image = samples["panda/cameras/agentview/rgb/compressed"]
    w = EpisodeWriter(small_disk, _meta("second"), chunk_size=30_000)
    with pytest.raises(EpisodeWriteError, match="disk is full") as err:
        for i in range(1000):
            image.data = payload
            w.write("panda/cameras/agentview/rgb/compressed", image, log_time=T0 + i)
    assert "second.mcap.part" in str(err.value) and "reel log recover" in str(err.value)
    with pytest.raises(EpisodeWriteError, match="disk is full"):  # the writer stays failed, it does not limp on
        w.write("panda/joint_states", samples["panda/joint_states"], log_time=T0)
    assert _digest(small_disk / "first.mcap") == before
    report = recover(small_disk / "second.mcap.part", small_disk.parent / "second.mcap")
    assert report.kept_messages >= 5, "the chunks flushed before the disk filled are kept"


def test_leftover_part_file_is_never_clobbered(tmp_path):
    (tmp_path / "ep.mcap.part").write_bytes(b"evidence")
    with pytest.raises(FileExistsError, match="reel log recover"):
        EpisodeWriter(tmp_path, _meta())
    assert (tmp_path / "ep.mcap.part").read_bytes() == b"evidence"


def test_unusable_directory_is_a_clear_error(tmp_path):
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("x")
    with pytest.raises(EpisodeWriteError, match="cannot create"):
        EpisodeWriter(blocker / "episodes", _meta())


def test_existing_episode_is_never_overwritten(tmp_path):
    EpisodeWriter(tmp_path, _meta()).close("success")
    with pytest.raises(FileExistsError, match="never overwritten"):
        EpisodeWriter(tmp_path, _meta())


def test_exception_inside_with_keeps_the_episode(tmp_path, samples):
    with pytest.raises(RuntimeError), EpisodeWriter(tmp_path, _meta()) as w:
        w.write("panda/joint_states", samples["panda/joint_states"], log_time=T0)
        raise RuntimeError("operator tripped over the cable")
    with EpisodeReader(tmp_path / "ep.mcap") as r:
        assert r.metadata.outcome == "unknown"
        assert "cable" in next(r.messages("episode/outcome")).message.reason
        assert r.message_count == 3


def test_discard_deletes_the_part_file(tmp_path):
    w = EpisodeWriter(tmp_path, _meta())
    w.discard()
    assert list(tmp_path.iterdir()) == []


def _bulk_vs_library(bulk: bool) -> bytes:
    """Two chunks of interleaved messages on three channels (out-of-order log times included), written by
    mcap's own ``add_message`` or by ``mcap_io.add_messages``; returns the file's bytes."""
    out = io.BytesIO()
    writer = McapWriter(out, chunk_size=1 << 62, compression=CompressionType.ZSTD)
    writer.start(profile="", library="test")
    schema = writer.register_schema(name="s", encoding="protobuf", data=b"x")
    channels = [writer.register_channel(f"t{i}", "protobuf", schema) for i in range(3)]
    rng = np.random.default_rng(3)
    for chunk in range(2):
        batch = [
            (channels[i % 3], T0 + chunk * 10**9 + int(rng.integers(0, 10**8)), T0 + i, rng.bytes(i % 50), i)
            for i in range(40)
        ]
        if bulk:
            add_messages(writer, batch)
        else:
            for channel_id, log_time, publish_time, data, sequence in batch:
                writer.add_message(channel_id, log_time, data, publish_time, sequence)
        writer.flush()
    writer.finish()
    return out.getvalue()


def test_bulk_appended_messages_write_the_bytes_mcaps_own_writer_does():
    """The recorder's one-pass append writes the very records, message indexes, statistics and CRCs that
    mcap's per-message ``add_message`` does: the two files are byte for byte the same."""
    assert _bulk_vs_library(bulk=True) == _bulk_vs_library(bulk=False)
