"""Cameras render RGB, metric depth and part segmentation, with calibration that projects the world right."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from roboreel.control.env import EnvConfig, PandaEnv
from roboreel.control.tasks.registry import get_task
from roboreel.control.world.cameras import CAMERA_NAMES

SIZE = 64


@pytest.fixture(scope="module")
def env():
    env = PandaEnv(get_task("pick_place_cube"), EnvConfig(cameras=CAMERA_NAMES, image_size=SIZE))
    env.reset(0)
    yield env
    env.close()


def test_every_camera_gives_rgb_depth_and_segmentation(env):
    obs = env.observe()
    for camera in CAMERA_NAMES:
        rgb, depth, seg = obs[f"{camera}/rgb"], obs[f"{camera}/depth"], obs[f"{camera}/segmentation"]
        assert rgb.shape == (SIZE, SIZE, 3) and rgb.dtype == np.uint8 and rgb.std() > 5
        assert depth.shape == (SIZE, SIZE) and depth.dtype == np.float32
        assert 0.02 < float(np.median(depth)) < 5.0, "depth is in metres"
        assert seg.shape == (SIZE, SIZE) and seg.dtype == np.int32


@pytest.mark.parametrize("camera", ["agentview", "side"])
def test_calibration_projects_the_cube_onto_its_own_pixels(env, camera):
    frame = env.render(camera)
    cube_id = env.scene.part_ids["cube_1"]
    assert (frame.segmentation == cube_id).any(), f"the cube is visible in {camera}"
    centre = env.data.body(env.scene.parts["cube_1"].body).xpos + np.array([0, 0, 0.02])
    world_to_cam = np.linalg.inv(frame.extrinsics)
    p = world_to_cam[:3, :3] @ centre + world_to_cam[:3, 3]
    assert p[2] > 0, "OpenCV convention: +z forward"
    u, v = (frame.intrinsics @ (p / p[2]))[:2]
    ys, xs = np.nonzero(frame.segmentation == cube_id)
    assert abs(u - xs.mean()) < 3 and abs(v - ys.mean()) < 3
    assert abs(frame.depth[int(v), int(u)] - p[2]) < 0.05, "depth at the cube's pixel is its distance along z"


def test_segmentation_ids_name_parts(env):
    frame = env.render("agentview")
    visible = set(np.unique(frame.segmentation)) - {0}
    names = {i: n for n, i in env.scene.part_ids.items()}
    assert {"main_table", "cube_1", "plate_1"} <= {names[i] for i in visible}


def test_a_robot_asked_for_segmentation_publishes_each_cameras_part_ids_beside_its_images():
    from roboreel.control.loop import RobotLoop
    from roboreel.control.robot_node import RobotNode, RobotNodeConfig
    from roboreel.schemas.transport import open_session

    config = RobotNodeConfig(task="pick_place_cube", cameras=("agentview",), image_size=SIZE, segmentation=True)
    session = open_session()
    try:
        robot = RobotNode(session, config)
        ids = robot.describe()["segmentation_ids"]
        robot.close()
    finally:
        session.close()
    assert set(ids) >= {"cube_1", "plate_1"}
    sent: dict = {}
    env = PandaEnv(get_task("pick_place_cube"), EnvConfig(cameras=(), image_size=SIZE))
    try:
        for segmentation in (True, False):
            sent.clear()
            loop = RobotLoop(env, sent.__setitem__, cameras=("agentview",), segmentation=segmentation)
            loop.reset(0)
            topic = "panda/cameras/agentview/segmentation"
            assert (topic in sent) == segmentation
        loop = RobotLoop(env, sent.__setitem__, cameras=("agentview",), segmentation=True)
        loop.reset(0)
        message = sent["panda/cameras/agentview/segmentation"]
        pixels = np.frombuffer(message.data, "<i4").reshape(message.height, message.width)
        np.testing.assert_array_equal(pixels, env.render("agentview").segmentation)
        assert message.encoding == "32SC1" and (pixels == ids["cube_1"]).any(), "the cube's pixels carry its id"
    finally:
        env.close()


def test_a_recording_with_segmentation_names_its_ids_in_the_episode(tmp_path):
    from roboreel.cli.main import main as reel
    from roboreel.replay.episode_reader import EpisodeReader
    from roboreel.replay.index import episodes_in

    argv = ["record", "--task", "pick_place_cube", "--device", "scripted", "--episodes", "1", "--max-steps", "3",
            "--cameras", "agentview", "--image-size", "32", "--segmentation", "--out", str(tmp_path)]  # fmt: skip
    assert reel(argv) == 0
    with EpisodeReader(episodes_in(tmp_path)[0]) as reader:
        ids = dict(pair.split("=") for pair in reader.metadata.extra["segmentation_ids"].split(","))
        topics = {t.topic: t.count for t in reader.topics()}
    assert {"cube_1", "plate_1"} <= set(ids) and topics["panda/cameras/agentview/segmentation"] >= 3


def test_the_objects_clouds_from_a_robots_segmented_depth_land_where_the_objects_are():
    from roboreel.control.imitation.observe import ObservationError, object_clouds
    from roboreel.control.loop import RobotLoop

    env = PandaEnv(get_task("pick_place_cube"), EnvConfig(cameras=(), image_size=128))
    try:
        sent: dict = {}
        loop = RobotLoop(env, lambda topic, m: sent.__setitem__(topic.removeprefix("panda/"), m),
                         cameras=("agentview",), segmentation=True)  # fmt: skip
        loop.reset(3)
        clouds = object_clouds(sent, ("agentview",), env.scene.part_ids)
        truth = env.object_poses()
        for name in ("cube_1", "plate_1"):
            assert len(clouds[name]) > 20, name
            gap = np.linalg.norm(clouds[name].mean(axis=0)[:2] - np.asarray(truth[name])[:2])
            assert gap < 0.02, (name, gap)  # the visible surface's centre, seen from above and aside
        table = clouds["main_table"]
        top = np.abs(table[:, 2] - np.median(table[:, 2])) < 0.005
        assert top.mean() > 0.9, "most of what the camera sees of the table is its flat top (the rest its edge)"
        del sent["cameras/agentview/segmentation"]
        with pytest.raises(ObservationError, match="--segmentation"):
            object_clouds(sent, ("agentview",), env.scene.part_ids)
    finally:
        env.close()


def test_the_cameras_clouds_are_fused_where_one_camera_sees_an_object_behind_another_in_a_few_pixels():
    from roboreel.control.imitation.observe import object_clouds
    from roboreel.control.loop import RobotLoop

    env = PandaEnv(get_task("suite_goal/put_mug_on_plate"), EnvConfig(cameras=(), image_size=128))
    try:
        sent: dict = {}
        cameras = ("agentview", "side", "eye_in_hand")
        loop = RobotLoop(env, lambda topic, m: sent.__setitem__(topic.removeprefix("panda/"), m),
                         cameras=cameras, segmentation=True)  # fmt: skip
        loop.reset(105)
        front = object_clouds(sent, ("agentview",), env.scene.part_ids)["porcelain_mug_1"]
        fused = object_clouds(sent, cameras, env.scene.part_ids)["porcelain_mug_1"]
        assert len(front) < 10 < 100 < len(fused), "the cabinet hides the mug from the front; the others see it"
        gap = np.linalg.norm(fused.mean(axis=0)[:2] - np.asarray(env.object_poses()["porcelain_mug_1"])[:2])
        assert gap < 0.03, gap  # every camera's points where the mug is: the fusion is in one frame
    finally:
        env.close()
