"""A view while it happens: served on loopback, and live from a running robot node over Zenoh."""

from __future__ import annotations

import ipaddress
import re
import signal
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import rerun.chunk as rrc

from roboreel.cli.main import main as reel
from roboreel.replay.view.live import LiveView
from roboreel.schemas.transport import open_session
from tests.nodes import live_robot, spawn, wait_until
from tests.test_datasets import write_known_episode
from tests.test_view import Rrd


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _listening(port: int) -> set[str]:
    """The addresses a TCP socket listens on at ``port`` (read from /proc/net/tcp and tcp6)."""
    found = set()
    for table, width in (("/proc/net/tcp", 4), ("/proc/net/tcp6", 16)):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.split(":")
            if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
                raw = bytes.fromhex(address)
                words = b"".join(raw[i : i + 4][::-1] for i in range(0, width, 4))  # each 32-bit word little-endian
                found.add(str(ipaddress.ip_address(words)))
    return found


@pytest.mark.parametrize(("bind", "expected"), [(None, "127.0.0.1"), ("0.0.0.0", "0.0.0.0")], ids=["default", "open"])
def test_a_served_view_listens_on_loopback_unless_bound_elsewhere(tmp_path, bind, expected):
    episode = write_known_episode(tmp_path, "ep0")
    grpc, web = _free_port(), _free_port()
    log = tmp_path / "view.log"
    args = ["view", str(episode), "--serve", "--grpc-port", str(grpc), "--web-port", str(web)]
    proc = spawn(*args, *(["--bind", bind] if bind else []), log=log)
    try:
        wait_until(lambda: "serving the web viewer" in log.read_text() or proc.poll() is not None, 90, "the server")
        assert proc.poll() is None, log.read_text()
        assert _listening(grpc) == {expected} and _listening(web) == {expected}, "the web viewer and the data server"
        assert f"http://127.0.0.1:{web}/" in log.read_text()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 0, log.read_text()
        assert "stopped serving: stopped by SIGTERM" in log.read_text()
        assert not _listening(grpc) and not _listening(web), "rerun's server stops with it"
    finally:
        if proc.poll() is None:
            proc.kill()


def _lags(rrd: Path, entities: list[str]) -> dict[str, np.ndarray]:
    """Per entity, for each row: when rerun logged it (its row id's time) minus its arrival at the view and minus
    its stamp (s). The stamp is the robot's simulated clock, which falls behind the wall clock on a loaded machine,
    so the view's own delay is the first."""
    lags: dict[str, list] = {e: [] for e in entities}
    for chunk in rrc.RrdReader(rrd).stream():
        if chunk.entity_path not in lags or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        logged = np.array([int.from_bytes(r[:8], "big") for r in batch.column("rerun.controls.RowId").to_pylist()])
        arrived = batch.column("message_log_time").cast("int64").to_numpy()
        stamped = batch.column("message_publish_time").cast("int64").to_numpy()
        lags[chunk.entity_path] += zip((logged - arrived) / 1e9, (logged - stamped) / 1e9, strict=True)
    return {e: np.array(v).reshape(-1, 2) for e, v in lags.items()}


def test_a_live_view_of_a_running_robot_shows_its_joints_and_cameras_within_a_second(tmp_path):
    """`reel view --live` as its own process, on a robot node stepping in real time; stopped by SIGTERM."""
    out, log = tmp_path / "live.rrd", tmp_path / "live.log"
    with live_robot(cameras=("agentview",), image_size=32) as (robot, _session, endpoint, _thread):
        proc = spawn("view", "--live", "--router", endpoint, "-o", str(out), log=log)
        try:
            wait_until(lambda: "showing panda/**" in log.read_text() or proc.poll() is not None, 90, "the live view")
            started = robot.stats.control_steps
            time.sleep(4)
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(30) == 0, log.read_text()
        finally:
            if proc.poll() is None:
                proc.kill()
        assert robot.stats.control_steps - started >= 40, "the robot went on stepping in real time"
    output = " ".join(log.read_text().split())
    assert "stopped by SIGTERM" in output
    shown, dropped = re.search(r"live view: ([\d,]+) messages .* dropped ([\d,]+) in \d+ batches", output).groups()
    # A batch may be dropped after the first, which logs the robot's model (and, with the task's model, compiles it)
    assert int(shown.replace(",", "")) > int(dropped.replace(",", "")), "a view this light shows most of it"

    camera, joint = "/panda/cameras/agentview/rgb/compressed", "/panda/joint_states/tf/panda_joint1"
    lags = _lags(out, [camera, "/panda/cameras/agentview/depth", joint, "/plots/panda/joint_states/panda_joint1"])
    for entity, lag in lags.items():
        assert len(lag) >= 20, f"{entity}: {len(lag)} rows"
        assert lag[:, 0].max() < 1.0, f"{entity} logged {lag[:, 0].max():.2f} s after it arrived"
        assert (lag[:, 1] >= lag[:, 0]).all(), "a message arrives after its stamp"
    # the entities of a file view (tests/test_view.py): metric depth, the robot drawn once and posed, the series
    rrd = Rrd(out)
    assert rrd.rows("/panda/cameras/agentview/depth", "DepthImage:meter")[0] == [1000.0]
    assert rrd.rows(joint, "Transform3D:child_frame")[0] == ["panda_link1"]
    meshes = [e for e in rrd.entities("/robot/panda/") if rrd.rows(e, "Asset3D:blob")]
    assert meshes and all(len(rrd.rows(e, "Asset3D:blob")) == 1 for e in meshes), "the robot model is logged once"
    assert rrd.rows("/plots/panda/task_status/success", "Scalars:scalars")
    assert rrd.blueprints, "the layout of a file view"
    assert "pick_place_cube" in rrd.rows("/episode", "TextDocument:text")[-1][0], "the task, from the robot's info"


def test_a_live_view_that_falls_behind_drops_whole_batches_and_counts_them(tmp_path):
    """A view more than ``max_lag`` behind lets the batch go: here every batch, so nothing reaches rerun."""
    with live_robot(cameras=("agentview",), image_size=32) as (_robot, _session, endpoint, _thread):
        session = open_session(connect=[endpoint])
        rec = rr.RecordingStream("roboreel")
        rec.save(tmp_path / "late.rrd")
        view = LiveView(session, rec, "panda", period=0.1, max_lag=0.0)
        stop = threading.Event()
        thread = threading.Thread(target=view.run, args=(stop,))
        thread.start()
        time.sleep(1.5)
        stop.set()
        thread.join(10)
        rec.flush()
        session.close()
    summary = view.summary
    assert summary.dropped > 100 and summary.dropped_batches >= 5
    assert summary.shown == 0 and summary.batches == 0
    assert f"dropped {summary.dropped:,} in {summary.dropped_batches} batches" in summary.describe()


def test_record_view_shows_the_recording_live(tmp_path, capsys):
    out = tmp_path / "view.rrd"
    args = ["--task", "pick_place_cube", "--device", "scripted", "--episodes", "1", "--out", str(tmp_path / "demos")]
    args += ["--speed", "2", "--max-steps", "40", "--cameras", "agentview", "--image-size", "32", "--view", str(out)]
    assert reel(["record", *args]) == 0
    assert "live view:" in capsys.readouterr().out
    rrd = Rrd(out)
    assert len(rrd.rows("/panda/cameras/agentview/rgb/compressed", "EncodedImage:blob")) >= 20
    assert rrd.rows("/plots/teleop/command/vx", "Scalars:scalars"), "the operator's input too"
