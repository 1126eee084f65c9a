"""LIBERO's five suites by name, on LIBERO's real files (the ``libero`` package, installed ``--no-deps`` by make)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
import yaml

from roboreel.cli.main import main as reel
from roboreel.control.tasks import libero
from roboreel.control.tasks.loader import dump_yaml, task_from_dict
from roboreel.control.tasks.registry import get_task
from roboreel.control.tasks.spec import TaskSpecError

SIZES = {"libero_spatial": 10, "libero_object": 10, "libero_goal": 10, "libero_10": 10, "libero_90": 90}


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
    """Acceptance 1 of issue 15, without rendering (a reset is cheap, a renderer is not): see the test below."""
    code = reel(["task", "check", suite, "--seeds", "20", "--json"])
    report = json.loads(capsys.readouterr().out)
    assert len(report["tasks"]) == SIZES[suite]
    assert [row for row in report["tasks"] if row["init_failures"]] == []
    assert code == 0


@pytest.mark.parametrize("suite", list(SIZES))
def test_a_scene_of_each_suite_renders_its_objects_from_agentview_and_eye_in_hand(suite):
    """Sampled: the suite's first task, its objects of interest seen from the front, the table from the hand."""
    from roboreel.control.env import EnvConfig, PandaEnv

    spec = get_task(libero.suite_task_names(suite)[0])
    env = PandaEnv(spec, EnvConfig(cameras=("agentview", "eye_in_hand"), image_size=96))
    try:
        env.reset(0)
        front, hand = env.render("agentview"), env.render("eye_in_hand")
        seen = {name for name, i in env.scene.part_ids.items() if (front.segmentation == i).any()}
        regions = {r.name: r.target for r in spec.regions}  # an object of interest may be a drawer: its cabinet
        assert {regions.get(n, n) for n in spec.objects_of_interest} <= seen, (spec.objects_of_interest, seen)
        assert hand.rgb.std() > 5 and (hand.segmentation > 0).mean() > 0.5  # a scene below the hand, not a blank
    finally:
        env.close()


def test_unknown_category_still_lists_the_known_ones(tmp_path):
    text = Path(libero.bddl_root() / "libero_goal" / "put_the_bowl_on_the_plate.bddl").read_text()
    bad = tmp_path / "bad.bddl"
    bad.write_text(text.replace("plate_1 - plate", "plate_1 - saucer"))
    from roboreel.control.world.scene import build_scene

    with pytest.raises(Exception, match=r"unknown object category 'saucer'.*known categories: .*akita_black_bowl"):
        build_scene(get_task(str(bad)))


def test_in_a_floor_scene_the_robot_stands_on_the_ground_and_reaches_the_floor():
    """libero_object's objects lie on the floor: a robot on a table-height pedestal could not reach them (its
    workspace box starts at its base), so in LIBERO's floor scenes it stands on the ground, 0.6 m back."""
    from roboreel.control.env import PandaEnv
    from roboreel.control.experts.planner import run_expert

    env = PandaEnv(get_task(libero.suite_task_names("libero_object")[0]))
    try:
        assert env.base_pos.tolist() == [-0.6, 0.0, 0.0]
        assert "robot_pedestal" not in {env.model.geom(i).name for i in range(env.model.ngeom)}
        assert run_expert(env, 0).success, "the expert picks a carton off the floor and puts it in the basket"
    finally:
        env.close()


@pytest.mark.parametrize(
    "name, robot_x",
    [
        ("libero_goal/put_the_bowl_on_the_plate", -0.66),  # LIBERO_Tabletop_Manipulation
        ("libero_10/KITCHEN_SCENE3_turn_on_the_stove_and_put_the_moka_pot_on_it", -0.66),
        ("libero_10/STUDY_SCENE1_pick_up_the_book_and_place_it_in_the_back_compartment_of_the_caddy", -0.55),
        ("libero_10/LIVING_ROOM_SCENE2_put_both_the_alphabet_soup_and_the_tomato_sauce_in_the_basket", -0.51),
    ],
)
def test_the_robot_stands_where_liberos_problem_class_stands_it(name, robot_x):
    """LIBERO stands its Panda per arena: its study table is set 0.2 m back and the living room's is 0.7 m long, so
    there the robot is 11 and 15 cm nearer the table's centre than at its 1 m tables (stood at -0.66 everywhere,
    the study's red mug was out of reach: 0 of 5)."""
    from roboreel.control.world.scene import build_scene

    assert get_task(name).robot_x == robot_x
    scene = build_scene(get_task(name))
    assert scene.robot_base[0] == pytest.approx(robot_x)


def test_an_object_in_an_open_drawer_is_placed_where_the_drawer_was_opened_to():
    """``(Open drawer)`` and ``(In bowl drawer)``: the drawer is opened before the bowl is put in, or the bowl is
    left inside the carcass, under its top, where no hand reaches it."""
    from roboreel.control.env import PandaEnv

    task = "pick_up_the_black_bowl_in_the_top_drawer_of_the_wooden_cabinet_and_place_it_on_the_plate"
    env = PandaEnv(get_task(f"libero_spatial/{task}"))
    try:
        for seed in range(3):
            env.reset(seed)
            assert all(env.init_values().values()), env.init_values()
    finally:
        env.close()
