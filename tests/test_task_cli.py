"""`reel task`: list, show (built-in and BDDL), check with seeds and variants, and clear errors."""

from __future__ import annotations

import json
from pathlib import Path

from roboreel.cli.main import main as reel

BDDL = Path(__file__).parent / "data" / "tasks" / "libero_open_drawer_bowl.bddl"


def test_task_list_names_tasks_and_suites(capsys):
    assert reel(["task", "list", "--json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    assert {"pick_place_cube", "stack_blocks", "bowl_on_plate", "open_drawer", "close_drawer", "kitchen"} <= set(
        listing["tasks"]
    )
    assert set(listing["suites"]) == {"suite_goal", "suite_object", "suite_kitchen"}


def test_task_show_kitchen_and_a_bddl_file(capsys):
    assert reel(["task", "show", "kitchen"]) == 0
    out = capsys.readouterr().out
    assert "TurnOff(flat_stove_1)" in out and "pot_1" in out
    assert reel(["task", "show", str(BDDL), "--json"]) == 0
    spec = json.loads(capsys.readouterr().out)
    assert spec["language"] == "open the top drawer of the cabinet and put the bowl in it"
    assert "Open(wooden_cabinet_1_top_region)" in spec["goal"]


def test_task_check_on_the_libero_example_passes(capsys):
    assert reel(["task", "check", str(BDDL), "--seeds", "20", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["init_failures"] == 0 and len(report["resets"]) == 20
    assert all(all(r["init"].values()) for r in report["resets"])
    assert set(report["resets"][0]["goal"]) == {
        "Open(wooden_cabinet_1_top_region)",
        "In(akita_black_bowl_1, wooden_cabinet_1_top_region)",
    }


def test_task_check_table_with_a_variant(capsys):
    assert reel(["task", "check", "stack_blocks", "--seeds", "3", "--variant", "distractor"]) == 0
    out = capsys.readouterr().out
    assert "On(distractor_0" in out and "all init predicates held" in out


def test_unknown_task_and_category_are_clear_errors(tmp_path, capsys):
    assert reel(["task", "show", "pick_place_cub"]) == 2
    assert "did you mean pick_place_cube" in capsys.readouterr().err
    bad = tmp_path / "bad.bddl"
    bad.write_text(BDDL.read_text().replace("akita_black_bowl_1 - akita_black_bowl", "akita_black_bowl_1 - teapot"))
    assert reel(["task", "check", str(bad), "--seeds", "1"]) == 2
    err = capsys.readouterr().err
    assert "teapot" in err and "akita_black_bowl" in err, "the error lists the categories that exist"
