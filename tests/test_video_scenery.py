"""A simulated video filmed from where the user says, against the background the user names; a camera that cannot see
the task is refused before anything is recorded."""

from __future__ import annotations

import numpy as np
import pytest

from roboreel.cli import video_cmd
from roboreel.cli.main import main as reel
from roboreel.control import video_demo, video_scenery
from roboreel.control.video_demo import CAMERA, SimDemonstrator
from roboreel.schemas.video import VideoSourceError

BASKET = "suite_goal/put_cube_in_basket"
BEHIND_THE_CABINET = (0.45, -0.62, 1.22)  # the demo camera's eye before it was raised


def _first(source: SimDemonstrator):
    frame = next(source.frames())
    source.close()
    return frame


def test_a_camera_that_does_not_see_the_objects_is_refused_naming_them_and_the_fix():
    with pytest.raises(VideoSourceError, match=r"does not see red_cube_1, basket_1 .*--camera-eye X,Y,Z"):
        SimDemonstrator(BASKET, camera_eye=BEHIND_THE_CABINET)


def test_without_an_eye_the_next_default_films_a_scene_the_first_cannot_see(monkeypatch):
    assert SimDemonstrator(BASKET).info.extra["camera_eye"] == "0.55,-0.35,1.5", "the default sees this scene"
    monkeypatch.setattr(video_demo, "DEFAULT_EYES", [np.array(BEHIND_THE_CABINET), np.array((0.55, 0.35, 1.5))])
    source = SimDemonstrator(BASKET)
    assert source.info.extra["camera_eye"] == "0.55,0.35,1.5"
    frame = _first(source)
    ids = dict(kv.split("=") for kv in source.info.extra["segmentation_ids"].split(","))
    assert {int(ids["red_cube_1"]), int(ids["basket_1"])} <= set(np.unique(frame.segmentation).tolist())


def test_an_eye_given_is_where_the_camera_stands_and_looks_from():
    eye, target = (0.2, -0.6, 1.4), (0.0, 0.05, 0.8)
    source = SimDemonstrator("pick_place_cube", camera_eye=eye, camera_target=target)
    frame = _first(source)
    assert np.allclose(frame.camera_pose[:3, 3], eye, atol=1e-6)
    forward = frame.camera_pose[:3, 2]  # OpenCV axes: +z looks ahead
    assert np.allclose(forward, (np.subtract(target, eye)) / np.linalg.norm(np.subtract(target, eye)), atol=1e-6)
    assert source.info.extra["camera_eye"] == "0.2,-0.6,1.4" and source.info.extra["camera_target"] == "0,0.05,0.8"


def test_a_background_changes_the_pixels_not_the_parts_and_the_robots_scene_is_not_dressed():
    plain, checker = (SimDemonstrator("pick_place_cube", scenery=name) for name in ("plain", "checker"))
    assert "scenery_wall_0" not in [plain.model.geom(i).name for i in range(plain.model.ngeom)]
    assert "scenery_wall_0" in [checker.model.geom(i).name for i in range(checker.model.ngeom)]
    a, b = _first(plain), _first(checker)
    table = a.segmentation == 1
    assert np.abs(a.rgb[table].astype(int) - b.rgb[table].astype(int)).mean() > 20, "the table looks different"
    objects = a.segmentation > 1
    assert (b.segmentation[objects] == a.segmentation[objects]).mean() > 0.99, "the objects are where they were"
    assert checker.info.extra["background"] == "checker" and CAMERA in checker.info.camera


def test_the_clis_backgrounds_are_the_scenerys_and_bad_values_are_usage_errors(capsys):
    assert set(video_cmd.BACKGROUNDS) == set(video_scenery.BACKGROUNDS)
    with pytest.raises(SystemExit):
        reel(["record-video", "--source", "sim:pick_place_cube", "--out", "x", "--camera-eye", "1,2"])
    assert "a point X,Y,Z in metres" in capsys.readouterr().err
    with pytest.raises(VideoSourceError, match="unknown background 'fog'"):
        video_scenery.background("fog")
