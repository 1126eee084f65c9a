"""Foreign MCAP files open read-only: what can be decoded is shown, the rest is listed, nothing crashes."""

from __future__ import annotations

import json

import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.writer import IndexType, Writer
from mcap_protobuf.writer import Writer as ProtobufWriter

from roboreel.cli.main import main as reel
from roboreel.replay.check import check_episode
from roboreel.replay.episode_reader import EpisodeReader, EpisodeReadError
from roboreel.replay.index import scan
from roboreel.schemas.messages import PoseInFrame
from tests.conftest import T0


def _custom_protobuf_type():
    """A message type that roboreel has never heard of, built at run time."""
    file = descriptor_pb2.FileDescriptorProto(name="acme/battery.proto", package="acme", syntax="proto3")
    msg = file.message_type.add(name="Battery")
    msg.field.add(
        name="voltage",
        number=1,
        type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
        label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL,
    )
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName("acme.Battery"))


@pytest.fixture
def foreign_file(tmp_path):
    path = tmp_path / "foxglove_only.mcap"
    battery = _custom_protobuf_type()
    with open(path, "wb") as f:
        writer = ProtobufWriter(f)
        for i in range(10):
            pose = PoseInFrame(frame_id="map")
            pose.pose.position.x = i
            writer.write_message("/robot/pose", pose, log_time=T0 + i, publish_time=T0 + i)
            writer.write_message("/robot/battery", battery(voltage=24.0 - i), log_time=T0 + i, publish_time=T0 + i)
        raw = writer._writer  # a JSON channel and a ROS 2 channel, as other recorders write them
        schema = raw.register_schema("Odometry", "jsonschema", b"{}")
        json_channel = raw.register_channel("/odom", "json", schema)
        ros_schema = raw.register_schema("sensor_msgs/msg/Imu", "ros2msg", b"float64 x")
        ros_channel = raw.register_channel("/imu", "cdr", ros_schema)
        for i in range(3):
            raw.add_message(json_channel, T0 + i, json.dumps({"x": i}).encode(), T0 + i)
            raw.add_message(ros_channel, T0 + i, b"\x00\x01\x00\x00" + bytes(8), T0 + i)
        writer.finish()
    return path


def test_foreign_file_shows_what_it_can(foreign_file):
    with EpisodeReader(foreign_file) as r:
        assert r.metadata is None and not r.is_episode
        topics = {t.topic: t for t in r.topics()}
        assert set(topics) == {"/robot/pose", "/robot/battery", "/odom", "/imu"}
        assert topics["/robot/pose"].decodable and topics["/robot/battery"].decodable
        assert not topics["/odom"].decodable and not topics["/imu"].decodable
        assert set(r.undecodable) == {"/odom", "/imu"}
        assert [m.message.voltage for m in r.messages("/robot/battery")][:2] == [24.0, 23.0]
        assert r.to_polars("/robot/pose")["x"].to_list() == [float(i) for i in range(10)]
        assert {m.topic for m in r.messages()} == {"/robot/pose", "/robot/battery"}
        assert len(list(r.iter_raw("/imu"))) == 3, "undecodable topics stay available as bytes"
        with pytest.raises(EpisodeReadError, match="cannot be decoded"):
            list(r.messages("/odom"))


def test_foreign_file_checks_with_warnings_only(foreign_file):
    problems = check_episode(foreign_file)
    assert problems and all(p.severity == "warning" for p in problems)
    assert any("not a roboreel episode" in p.what for p in problems)
    assert any(p.where == "/imu" and "not decodable" in p.what for p in problems)


def test_foreign_file_in_cli_and_index(foreign_file, capsys):
    assert reel(["log", "info", str(foreign_file)]) == 0
    out = capsys.readouterr().out
    assert "not a roboreel episode" in out and "skipped" in out and "/imu" in out
    frame = scan(foreign_file.parent)
    assert frame["status"].to_list() == ["foreign"]


def test_non_mcap_and_empty_files_are_clear_errors(tmp_path, capsys):
    junk = tmp_path / "notes.mcap"
    junk.write_text("not an mcap")
    with pytest.raises(EpisodeReadError, match="not an MCAP file"):
        EpisodeReader(junk)
    assert reel(["log", "info", str(junk)]) == 2
    assert "not an MCAP file" in capsys.readouterr().err
    assert reel(["log", "info", str(tmp_path / "missing.mcap")]) == 2
    assert "missing.mcap" in capsys.readouterr().err
    assert scan(tmp_path)["status"].to_list() == ["unreadable"]


@pytest.mark.parametrize("where", [0.2, 0.35, 0.5, 0.65, 0.8, 0.95])
def test_corrupt_bytes_are_reported_never_raised(synthetic_dir, where):
    data = bytearray((synthetic_dir / "ep-0.mcap").read_bytes())
    for i in range(int(len(data) * where), int(len(data) * where) + 8):
        data[i] ^= 0xFF  # flip a run of bytes: a chunk body, a length, an index entry, whatever lies there
    broken = synthetic_dir / "broken.mcap"
    broken.write_bytes(bytes(data))
    problems = check_episode(broken)
    assert any(p.severity == "error" for p in problems), problems
    assert reel(["log", "check", str(broken)]) == 1


def test_mcap_without_summary_is_read_linearly(tmp_path):
    path = tmp_path / "unindexed.mcap"
    with open(path, "wb") as f:
        w = Writer(
            f,
            use_chunking=False,
            index_types=IndexType.NONE,
            repeat_channels=False,
            repeat_schemas=False,
            use_statistics=False,
            use_summary_offsets=False,
        )
        w.start()
        schema = w.register_schema("Note", "jsonschema", b"{}")
        channel = w.register_channel("/notes", "json", schema)
        w.add_message(channel, T0, b"{}", T0)
        w.finish()
    with EpisodeReader(path) as r:
        assert [t.count for t in r.topics()] == [1]
