"""`reel imitate` end to end: one simulated video's plan executed by the Panda in layouts the video never showed."""

from __future__ import annotations

import json

from roboreel.cli.main import main as reel
from roboreel.learn.orion.imitate import layout_seeds
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.index import episodes_in
from roboreel.schemas import plan


def test_the_plan_of_one_video_puts_the_cube_on_the_plate_in_new_layouts(tmp_path, capsys):
    videos = tmp_path / "video"
    assert reel(["record-video", "--source", "sim:pick_place_cube", "--out", str(videos), "--frames", "40"]) == 0
    (video,) = episodes_in(videos)
    capsys.readouterr()
    out = tmp_path / "executions"
    argv = ["imitate", str(video), "--task", "pick_place_cube", "--layouts", "2", "--seed", "100", "--out", str(out)]
    assert reel([*argv, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert [la["seed"] for la in result["layouts"]] == [100, 101], "seeds the video (seed 0) did not use"
    assert result["success_rate"] >= 0.5, result
    assert all(la["reason"] for la in result["layouts"] if not la["success"]), "a failure says why"
    assert plan.plan_path(video).exists(), "the plan is kept beside its video"
    episodes = episodes_in(out / "pick_place_cube")
    assert len(episodes) == 2, "every execution is recorded"
    with EpisodeReader(episodes[0]) as reader:
        topics = {t.topic for t in reader.topics()}
    fused = {f"panda/cameras/{c}/segmentation" for c in ("agentview", "side", "eye_in_hand")}
    assert fused | {"panda/action"} <= topics, "the objects seen in every camera, by default"
    assert reel(argv) == 0, "the plan read back from its sidecar"
    assert "success rate" in capsys.readouterr().out
    one = ["--layouts", "1", "--camera", "agentview", "--json"]  # one camera: what the robot publishes then
    flow = ["imitate", str(video), "--task", "pick_place_cube", *one, "--method", "flow"]
    assert reel(flow) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["method"] == "flow" and result["plan"] == str(plan.plan_path(video, "flow"))
    assert episodes_in(video.with_name(video.name.removesuffix(".mcap") + "-imitate-flow") / "pick_place_cube")
    colour = ["imitate", str(video), "--task", "pick_place_cube", *one, "--localize", "colour"]
    assert reel(colour) == 0, "the OpenCV backend, the video's masks unused, end to end"
    result = json.loads(capsys.readouterr().out)
    assert result["plan"] == str(plan.plan_path(video, "colour")) and len(result["layouts"]) == 1
    assert [o.name for o in plan.read_plan(result["plan"])[0].objects] == ["cube_1", "plate_1"]
    assert reel(["imitate", str(video), "--task", "pick_place_cube", "--camera", "nose"]) == 2
    assert "'nose': the robot has no such camera; the robot's cameras are agentview" in capsys.readouterr().err


def test_layouts_leave_out_the_videos_own_seed():
    assert layout_seeds(0, 3, used=1) == [0, 2, 3]
    assert layout_seeds(100, 2, used=0) == [100, 101]
