"""LIBERO's five suites by name, on LIBERO's real files (the ``libero`` package, installed ``--no-deps`` by make)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from roboreel.cli.main import main as reel
from roboreel.control.tasks import libero
from roboreel.control.tasks.loader import dump_yaml, task_from_dict
from roboreel.control.tasks.registry import get_task
from roboreel.control.tasks.spec import TaskSpecError

SIZES = {"libero_spatial": 10, "libero_object": 10, "libero_goal": 10, "libero_10": 10, "libero_90": 90}
#: Files whose layout still finds no room (see the report of issue 15): our frying pan's disc (its handle
#: included) and shelf are larger than KITCHEN_SCENE9's regions allow, and two bowls on the cabinet's top.
KNOWN_LAYOUT_GAPS = {
    "libero_spatial/pick_up_the_black_bowl_in_the_top_drawer_of_the_wooden_cabinet_and_place_it_on_the_plate",
    *(
        f"libero_90/KITCHEN_SCENE9_{goal}"
        for goal in (
            "put_the_frying_pan_on_the_cabinet_shelf",
            "put_the_frying_pan_on_top_of_the_cabinet",
            "put_the_frying_pan_under_the_cabinet_shelf",
            "put_the_white_bowl_on_top_of_the_cabinet",
            "turn_on_the_stove",
            "turn_on_the_stove_and_put_the_frying_pan_on_it",
        )
    ),
}


def test_each_suite_lists_its_tasks_in_liberos_order(capsys):
    for suite, size in SIZES.items():
        assert reel(["task", "list", "--suite", suite, "--json"]) == 0
        tasks = list(json.loads(capsys.readouterr().out)["tasks"])
        assert len(tasks) == size and all(t.startswith(f"{suite}/") for t in tasks)
    assert reel(["task", "list", "--suite", "libero_goal", "--json"]) == 0
    goal = json.loads(capsys.readouterr().out)["tasks"]
    assert list(goal)[:2] == [
        "libero_goal/open_the_middle_drawer_of_the_cabinet",
        "libero_goal/put_the_bowl_on_the_stove",
    ]
    assert goal["libero_goal/put_the_bowl_on_the_plate"] == "Put the bowl on the plate"


def test_a_task_by_name_is_its_file_named_for_the_suite():
    spec = get_task("libero_goal/put_the_bowl_on_the_plate")
    assert spec.name == "libero_goal/put_the_bowl_on_the_plate"
    assert spec.extra["problem"] == "LIBERO_Tabletop_Manipulation"
    # top_region twice, once per target, as LIBERO names them: <target>_<region>
    assert {"wooden_cabinet_1_top_region", "wine_rack_1_top_region"} <= {r.name for r in spec.regions}
    back = task_from_dict(yaml.safe_load(dump_yaml(spec)), spec.source)  # YAML keys regions by local name
    assert set(back.regions) == set(spec.regions) and replace(back, regions=()) == replace(spec, regions=())


def test_files_are_found_in_a_folder_given_and_the_error_says_how_to_get_them(tmp_path, monkeypatch, capsys):
    checkout = libero.bddl_root().parents[1]  # .../libero: laid out as a LIBERO checkout's libero/libero/...
    monkeypatch.setenv(libero.ENV_VAR, "")  # --libero sets it for the process: undone after the test
    assert (
        reel(
            [
                "task",
                "show",
                "libero_10/KITCHEN_SCENE8_put_both_moka_pots_on_the_stove",
                "--libero",
                str(checkout.parent),
            ]
        )
        == 0
    )
    assert "moka_pot_2" in capsys.readouterr().out
    assert reel(["task", "list", "--suite", "libero_90", "--libero", str(tmp_path)]) == 2
    error = capsys.readouterr().err
    assert str(tmp_path) in error and "pip install --no-deps libero==0.1.1" in error
    monkeypatch.setenv(libero.ENV_VAR, "")
    with pytest.raises(TaskSpecError, match=r"did you mean .*libero_goal/put_the_bowl_on_the_plate"):
        get_task("libero_goal/put_the_bowl_on_the")


@pytest.mark.parametrize("suite", list(SIZES))
def test_every_file_of_the_suite_loads_and_resets_with_its_init_holding_under_20_seeds(suite, capsys):
    code = reel(["task", "check", suite, "--seeds", "20", "--json"])
    report = json.loads(capsys.readouterr().out)
    failed = {row["task"] for row in report["tasks"] if row["init_failures"]}
    assert len(report["tasks"]) == SIZES[suite]
    assert failed == {t for t in KNOWN_LAYOUT_GAPS if t.startswith(f"{suite}/")}, report
    assert code == (1 if failed else 0)


@pytest.mark.parametrize(
    "task",
    [
        "libero_goal/put_the_bowl_on_the_plate",
        "libero_90/STUDY_SCENE3_pick_up_the_book_and_place_it_in_the_front_compartment_of_the_caddy",
    ],
)
def test_a_libero_scene_renders_from_agentview_and_eye_in_hand(task):
    from roboreel.control.env import EnvConfig, PandaEnv

    env = PandaEnv(get_task(task), EnvConfig(cameras=("agentview", "eye_in_hand"), image_size=64))
    try:
        env.reset(0)
        for camera in ("agentview", "eye_in_hand"):
            frame = env.render(camera)
            assert frame.rgb.shape == (64, 64, 3) and frame.rgb.std() > 5  # a scene, not a blank
            assert len(np.unique(frame.segmentation)) > 2  # table, robot and something on it
    finally:
        env.close()


def test_unknown_category_still_lists_the_known_ones(tmp_path):
    text = Path(libero.bddl_root() / "libero_goal" / "put_the_bowl_on_the_plate.bddl").read_text()
    bad = tmp_path / "bad.bddl"
    bad.write_text(text.replace("plate_1 - plate", "plate_1 - saucer"))
    from roboreel.control.world.scene import build_scene

    with pytest.raises(Exception, match=r"unknown object category 'saucer'.*known categories: .*akita_black_bowl"):
        build_scene(get_task(str(bad)))
