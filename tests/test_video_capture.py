"""Video episodes: the simulated demonstrator, exported frame folders and the RealSense guard, end to end.

Every test records a real episode and reads it back with the episode reader; folders are
generated in tmp_path with OpenCV, and the simulated source renders small images so the
whole file runs in seconds.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import numpy as np
import pytest

from roboreel.cli import video_cmd
from roboreel.control.env import PandaEnv
from roboreel.control.tasks.registry import get_task
from roboreel.control.video_demo import SimDemonstrator
from roboreel.control.world.cameras import intrinsics
from roboreel.recorder.video import FolderSource, VideoCaptureError, open_source, record_video
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.schemas.codec import to_ns
from roboreel.schemas.video import Intrinsics, SourceInfo, VideoFrame, VideoSourceError

SIZE = 64
FRAMES = 30
W, H = 40, 32


def _messages(reader: EpisodeReader, topic: str) -> list:
    return [m.message for m in reader.messages([topic])]


def _image(height: int, width: int, seed: int) -> np.ndarray:
    """A smooth colour image (JPEG keeps it within a few grey levels)."""
    yy, xx = np.mgrid[0:height, 0:width]
    r = xx * 200 // max(1, width - 1) + 10 * seed
    g = yy * 255 // max(1, height - 1)
    return np.stack([r, g, np.full_like(xx, 90 + seed)], axis=-1).astype(np.uint8)


def _write_take(folder, frames: int = 3, fps: float = 15.0) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """rgb/N.png + depth/N.png (16-bit mm) + intrinsics.json, as a phone export would hold them."""
    (folder / "rgb").mkdir(parents=True)
    (folder / "depth").mkdir()
    rng = np.random.default_rng(0)
    rgbs, depths = [], []
    for i in range(frames):
        rgb, depth = _image(H, W, i), rng.integers(0, 6000, (H, W), dtype=np.uint16)
        assert cv2.imwrite(str(folder / "rgb" / f"{i:06d}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        assert cv2.imwrite(str(folder / "depth" / f"{i:06d}.png"), depth)
        rgbs.append(rgb)
        depths.append(depth)
    intrinsics = {"fx": 50.5, "fy": 51.0, "cx": 19.5, "cy": 15.5, "width": W, "height": H, "fps": fps}
    (folder / "intrinsics.json").write_text(json.dumps(intrinsics))
    return rgbs, depths


# --- the simulated demonstrator ------------------------------------------------------------


@pytest.fixture(scope="module")
def sim_episode(tmp_path_factory):
    source = SimDemonstrator("pick_place_cube", frames=FRAMES, fps=10.0, image_size=SIZE, seed=3)
    k = intrinsics(source.model, "demo", SIZE, SIZE)
    path = record_video(source, tmp_path_factory.mktemp("sim"), episode_id="sim-demo")
    return path, k


def test_sim_demonstration_is_a_readable_video_episode(sim_episode):
    path, k = sim_episode
    assert path.name == "sim-demo.mcap" and not path.with_name("sim-demo.mcap.part").exists()
    with EpisodeReader(path) as reader:
        meta = reader.metadata
        assert (meta.source, meta.robot, meta.task_id, meta.outcome) == ("video", "video", "pick_place_cube", "success")
        assert meta.language_instruction == "put the red cube on the plate"
        assert {"model.xml", "task.yaml"} <= set(reader.attachments())
        assert not any(t.topic.endswith("action") for t in reader.topics()), "a video episode has no actions"
        jpegs = _messages(reader, "video/cameras/demo/rgb/compressed")
        depths = _messages(reader, "video/cameras/demo/depth")
        calibrations = _messages(reader, "video/cameras/demo/calibration")
    assert len(jpegs) == len(depths) == FRAMES
    rgb = cv2.imdecode(np.frombuffer(jpegs[0].data, np.uint8), cv2.IMREAD_COLOR)
    assert rgb.shape == (SIZE, SIZE, 3) and rgb.std() > 5
    assert depths[0].encoding == "16UC1" and depths[0].step == 2 * SIZE
    assert len(calibrations) == 3, "at the start and once per second of the 2.9 s clip"
    assert np.allclose(calibrations[0].K, k.flatten()), "the calibration is the renderer's intrinsics"
    assert (calibrations[0].width, calibrations[0].height) == (SIZE, SIZE)
    stamps = [to_ns(m.timestamp) for m in jpegs]
    assert np.allclose(np.diff(stamps), 1e8, atol=1e6), "frames 0.1 s apart in simulated time"


def test_sim_depth_calibration_and_camera_pose_put_the_table_top_at_its_height(sim_episode):
    """Back-projecting the table's pixels with depth (mm), K and the tf pose lands on the table top (z = 0.80 m)."""
    path, k = sim_episode
    with EpisodeReader(path) as reader:
        ids = dict(pair.split("=") for pair in reader.metadata.extra["segmentation_ids"].split(","))
        depth_msg = _messages(reader, "video/cameras/demo/depth")[0]
        seg_msg = _messages(reader, "video/cameras/demo/segmentation")[0]
        tf = _messages(reader, "video/tf")[0].transforms[0]
    depth = np.frombuffer(depth_msg.data, "<u2").reshape(SIZE, SIZE)
    seg = np.frombuffer(seg_msg.data, "<i4").reshape(SIZE, SIZE)
    table = seg == int(ids["main_table"])
    assert table.sum() > SIZE * SIZE / 4, "the table fills a good part of the view"
    mm = depth[table].astype(float)
    assert 500 < np.median(mm) < 1500 and mm.min() > 0, "the table is 0.5-1.5 m from the demo camera"
    v, u = np.nonzero(table)
    rays = np.linalg.inv(k) @ np.stack([u + 0.5, v + 0.5, np.ones_like(u)])
    cam = rays * (mm / 1000.0)
    q = tf.rotation
    x, y, z, w = q.x, q.y, q.z, q.w
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    world = rot @ cam + np.array([[tf.translation.x], [tf.translation.y], [tf.translation.z]])
    assert tf.parent_frame_id == "world" and tf.child_frame_id == "demo"
    assert abs(np.median(world[2]) - 0.80) < 0.01


def test_sim_object_really_moves_onto_its_goal(sim_episode):
    path, _k = sim_episode
    with EpisodeReader(path) as reader:
        states = _messages(reader, "video/object_states")
        status = _messages(reader, "video/task_status")

    def pos(msg, name):
        pose = next(o.pose for o in msg.objects if o.name == name)
        return np.array([pose.position.x, pose.position.y, pose.position.z])

    first, last = pos(states[0], "cube_1"), pos(states[-1], "cube_1")
    assert np.linalg.norm(last[:2] - first[:2]) > 0.1, "the hand carried the cube across the table"
    plate = pos(states[-1], "plate_1")
    assert np.linalg.norm(last[:2] - plate[:2]) < 0.03 and 0 < last[2] - plate[2] < 0.03, "it rests on the plate"
    assert not status[0].success and status[-1].success
    assert status[-1].predicates[0].predicate == "On(cube_1, plate_1)"


def test_sim_demonstration_starts_from_the_robot_envs_layout(sim_episode):
    """The same seed lays the task out as PandaEnv.reset does, so video and robot episodes share their scenes."""
    path, _k = sim_episode
    with EpisodeReader(path) as reader:
        first = _messages(reader, "video/object_states")[0]
    env = PandaEnv(get_task("pick_place_cube"))
    env.reset(3)
    for name, pose in env.object_poses().items():
        stored = next(o.pose.position for o in first.objects if o.name == name)
        assert np.allclose([stored.x, stored.y, stored.z], pose[:3], atol=1e-4), name


def test_sim_source_refuses_what_it_cannot_demonstrate():
    with pytest.raises(VideoSourceError, match="On/In goals"):
        SimDemonstrator("open_drawer", frames=60)
    with pytest.raises(VideoSourceError, match=r"needs at least \d+ frames"):
        SimDemonstrator("pick_place_cube", frames=5, fps=10.0)
    with pytest.raises(ValueError, match="unknown task"):
        SimDemonstrator("no_such_task")


# --- a folder of frames --------------------------------------------------------------------


def test_folder_source_round_trips_depth_exactly_and_rgb_nearly(tmp_path):
    rgbs, depths = _write_take(tmp_path / "take", fps=15.0)
    path = record_video(FolderSource(tmp_path / "take"), tmp_path / "out", episode_id="take", jpeg_quality=95)
    with EpisodeReader(path) as reader:
        meta = reader.metadata
        jpegs = _messages(reader, "video/cameras/phone/rgb/compressed")
        depth_msgs = _messages(reader, "video/cameras/phone/depth")
        calibration = _messages(reader, "video/cameras/phone/calibration")[0]
        assert json.loads(reader.attachments()["intrinsics.json"][1])["fx"] == 50.5
    assert (meta.source, meta.outcome) == ("video", "unknown"), "footage without a task has no known outcome"
    assert meta.extra["video_source"] == f"folder:{tmp_path / 'take'}"
    assert len(jpegs) == len(depth_msgs) == 3
    for jpeg, depth_msg, rgb, depth in zip(jpegs, depth_msgs, rgbs, depths, strict=True):
        stored = np.frombuffer(depth_msg.data, "<u2").reshape(H, W)
        assert np.array_equal(stored, depth), "depth is stored bit for bit"
        decoded = cv2.cvtColor(cv2.imdecode(np.frombuffer(jpeg.data, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        assert np.abs(decoded.astype(int) - rgb).mean() < 2.0
    assert list(calibration.K) == [50.5, 0, 19.5, 0, 51.0, 15.5, 0, 0, 1]
    assert list(calibration.P) == [50.5, 0, 19.5, 0, 0, 51.0, 15.5, 0, 0, 0, 1, 0]
    stamps = [to_ns(m.timestamp) for m in jpegs]
    assert np.allclose(np.diff(stamps), 1e9 / 15, atol=1)


def test_folder_source_reads_a_record3d_export(tmp_path):
    """Record3D: metadata.json with column-major K, w/h, fps and ARKit poses; depth at a lower resolution."""
    take = tmp_path / "r3d"
    (take / "rgb").mkdir(parents=True)
    (take / "depth").mkdir()
    small = np.array([[0.5, 1.25], [2.0, np.nan]], dtype=np.float32)  # metres, 2x2 for a 4x4 colour image
    for i in range(2):
        cv2.imwrite(str(take / "rgb" / f"{i}.jpg"), _image(4, 4, i))
        np.save(take / "depth" / f"{i}.npy", small)
    metadata = {
        "K": [3.0, 0, 0, 0, 3.5, 0, 2.0, 1.5, 1],
        "w": 4,
        "h": 4,
        "dw": 2,
        "dh": 2,
        "fps": 30,
        "poses": [[0, 0, 0, 1, 0.1, 0.2, 0.3]] * 2,
    }
    (take / "metadata.json").write_text(json.dumps(metadata))
    source = FolderSource(take)
    assert (source.info.intrinsics.fx, source.info.intrinsics.fy) == (3.0, 3.5)
    assert (source.info.intrinsics.cx, source.info.intrinsics.cy) == (2.0, 1.5)
    path = record_video(source, tmp_path / "out", episode_id="r3d")
    with EpisodeReader(path) as reader:
        depth = np.frombuffer(_messages(reader, "video/cameras/phone/depth")[0].data, "<u2").reshape(4, 4)
        tf = _messages(reader, "video/tf")[0].transforms[0]
    expected = np.array([[500, 500, 1250, 1250], [500, 500, 1250, 1250], [2000, 2000, 0, 0], [2000, 2000, 0, 0]])
    assert np.array_equal(depth, expected), "nearest-neighbour upsampling, NaN = no reading (0)"
    assert (tf.translation.x, tf.translation.y, tf.translation.z) == (0.1, 0.2, 0.3)
    # ARKit's identity camera looks along -z with +y up: in OpenCV axes that is a half turn about x.
    assert abs(abs(tf.rotation.x) - 1) < 1e-9 and abs(tf.rotation.w) < 1e-9


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda take: (take / "intrinsics.json").unlink(), "has no intrinsics: add intrinsics.json"),
        (lambda take: (take / "depth" / "000002.png").unlink(), "3 frames but .* has 2; e.g. .*000002.png"),
        (lambda take: [p.unlink() for p in (take / "rgb").iterdir()], "holds no RGB frames"),
        (lambda take: (take / "rgb" / "000000.png").write_bytes(b"not a png"), "cannot read .*000000.png"),
        (
            lambda take: cv2.imwrite(str(take / "depth" / "000000.png"), np.zeros((H, W), np.uint8)),
            "8-bit uint8 image; depth PNGs must be 16-bit",
        ),
        (
            lambda take: (take / "intrinsics.json").write_text(json.dumps({"K": [1, 0, 2, 0, 1, 2, 3, 4, 1]})),
            "cannot tell whether K",
        ),
        (lambda take: (take / "intrinsics.json").write_text('{"focal": 1}'), "neither fx, fy, cx, cy nor K.*: focal"),
        (lambda take: (take / "intrinsics.json").write_text('{"fx": 1, "fy": 1}'), "gives fx but not 'cx'"),
        (lambda take: (take / "intrinsics.json").write_text('{"fx": 50, "fy": 50, "cx": 20, "cy": 16}'), "no fps"),
        (
            lambda take: (take / "intrinsics.json").write_text('{"fx": 1, "fy": 1, "cx": 1, "cy": 1, "width": 64}'),
            "describes 64x32 images but .* is 40x32",
        ),
    ],
    ids=[
        "no-intrinsics",
        "count-mismatch",
        "no-frames",
        "unreadable-first",
        "8-bit-depth",
        "ambiguous-K",
        "no-K",
        "partial-K",
        "no-fps",
        "wrong-size",
    ],
)
def test_folder_errors_name_the_file_and_the_fix(tmp_path, damage, message):
    take = tmp_path / "take"
    _write_take(take)
    damage(take)
    with pytest.raises(VideoSourceError, match=message):
        FolderSource(take)  # before any episode is opened


def test_missing_folder_and_unknown_source(tmp_path):
    with pytest.raises(VideoSourceError, match="is not a folder"):
        open_source(f"folder:{tmp_path / 'nope'}")
    with pytest.raises(VideoSourceError, match="missing: a video folder holds RGB"):
        FolderSource(tmp_path)
    with pytest.raises(VideoSourceError, match=r"unknown video source 'webcam'; use sim:TASK \| folder:PATH"):
        video_cmd.open_video_source("webcam")
    with pytest.raises(VideoSourceError, match=r"unknown video source 'webcam'; use folder:PATH \| realsense"):
        open_source("webcam")  # the recorder's own sources: sim:TASK is opened by the command, from roboreel.control
    with pytest.raises(VideoSourceError, match=r"name the task, e\.g\. sim:pick_place_cube"):
        video_cmd.open_video_source("sim:")
    with pytest.raises(VideoSourceError, match=r"give the folder, e\.g\. folder:\./take1"):
        video_cmd.open_video_source("folder:")


def test_a_frame_that_breaks_midway_keeps_the_frames_before_it(tmp_path):
    take = tmp_path / "take"
    _write_take(take, frames=4)
    (take / "rgb" / "000002.png").write_bytes(b"\x89PNG truncated")
    with pytest.raises(VideoCaptureError, match=r"failed after 2 frames: cannot read .*000002.png") as caught:
        record_video(FolderSource(take), tmp_path / "out", episode_id="broken")
    path = caught.value.path
    assert path == tmp_path / "out" / "broken.mcap" and caught.value.frames == 2
    assert not path.with_name("broken.mcap.part").exists(), "the episode is closed"
    with EpisodeReader(path) as reader:
        assert reader.indexed
        assert reader.metadata.outcome == "failure"
        outcome = _messages(reader, "episode/outcome")[0]
        assert "000002.png" in outcome.reason
        assert len(_messages(reader, "video/cameras/phone/depth")) == 2


class _StoppedByOperator:
    """A live source whose operator presses Ctrl-C after two frames (what ends a RealSense recording)."""

    def __init__(self, info: SourceInfo) -> None:
        self.info = info
        self.closed = False

    def frames(self):
        for i in range(2):
            yield VideoFrame(10**18 + i * 10**8, _image(H, W, i), np.full((H, W), 900, np.uint16))
        raise KeyboardInterrupt

    def close(self) -> None:
        self.closed = True


def test_ctrl_c_ends_a_live_recording_and_keeps_it(tmp_path):
    info = SourceInfo("test-camera", "cam", Intrinsics(40.0, 40.0, 20.0, 16.0, W, H), fps=10.0, live=True)
    source = _StoppedByOperator(info)
    path = record_video(source, tmp_path, episode_id="live")
    assert source.closed
    with EpisodeReader(path) as reader:
        assert reader.metadata.outcome == "unknown"
        assert "stopped by the operator after 2 frames" in _messages(reader, "episode/outcome")[0].reason
        depth = _messages(reader, "video/cameras/cam/depth")
        assert len(depth) == 2 and [to_ns(m.timestamp) for m in depth] == [10**18, 10**18 + 10**8]


def test_realsense_without_its_bindings_says_what_to_install():
    try:
        import pyrealsense2  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("pyrealsense2 is installed: this checks the message shown where it is not")
    with pytest.raises(VideoSourceError, match="pip install pyrealsense2"):
        open_source("realsense:0123456789")


# --- the command ---------------------------------------------------------------------------


def _reel(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="reel")
    video_cmd.add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.run(args)


def test_cli_records_a_folder_and_prints_a_summary(tmp_path, capsys):
    _write_take(tmp_path / "take")
    out = tmp_path / "dataset"
    code = _reel(["record-video", "--source", f"folder:{tmp_path / 'take'}", "--out", str(out), "--episode-id", "cli"])
    printed = capsys.readouterr().out
    assert code == 0
    assert (out / "cli.mcap").exists()
    for row in ("frames", "duration", "size", "file", "outcome"):
        assert row in printed
    assert "cli.mcap" in printed and "│ 3 " in printed


def test_cli_sim_source_end_to_end(tmp_path, capsys):
    argv = ["record-video", "--source", "sim:stack_blocks", "--out", str(tmp_path), "--frames", "30"]
    code = _reel([*argv, "--image-size", "32", "--episode-id", "stack"])
    printed = capsys.readouterr().out
    assert code == 0 and "success" in printed and "30" in printed
    with EpisodeReader(tmp_path / "stack.mcap") as reader:
        assert reader.metadata.task_id == "stack_blocks" and reader.metadata.outcome == "success"


def test_cli_failure_keeps_the_episode_and_exits_1(tmp_path, capsys):
    take = tmp_path / "take"
    _write_take(take, frames=3)
    (take / "depth" / "000001.png").write_bytes(b"garbage")
    code = _reel(["record-video", "--source", f"folder:{take}", "--out", str(tmp_path / "o"), "--episode-id", "bad"])
    captured = capsys.readouterr()
    assert code == 1
    assert "failure" in captured.out and "000001.png" in captured.err
    assert (tmp_path / "o" / "bad.mcap").exists()


def test_cli_help_describes_the_sources(capsys):
    with pytest.raises(SystemExit) as done:
        _reel(["record-video", "--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    for words in ("sim:TASK", "folder:PATH", "realsense[:SERIAL]", "Record3D", "pip install", "--frames"):
        assert words in text


def test_the_recorder_side_does_not_import_control():
    """ARCHITECTURE.md section 1: the recorder uses schemas only; sim:TASK comes from roboreel.control via the CLI."""
    code = (
        "import sys, roboreel.recorder.video, roboreel.schemas.video; "
        "print(sorted(m for m in sys.modules if m.startswith(('roboreel.control', 'roboreel.cli'))))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
