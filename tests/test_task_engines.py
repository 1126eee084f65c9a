"""The task-check and expert-check engines (control), and the expert's plan as a field of the task spec."""

from __future__ import annotations

import dataclasses
import json

import pytest

from roboreel.cli.main import main as reel
from roboreel.control.experts.planner import plan_for
from roboreel.control.task_check import check_task
from roboreel.control.tasks.loader import dump_yaml, load_task_file, task_to_dict
from roboreel.control.tasks.registry import get_task
from roboreel.control.tasks.spec import Predicate, TaskSpecError


def test_kitchens_plan_is_part_of_its_spec_and_survives_the_yaml_an_episode_carries(tmp_path):
    kitchen = get_task("kitchen")
    assert kitchen.plan[0] == Predicate("TurnOn", ("flat_stove_1",)) and len(kitchen.plan) == 5
    assert kitchen.plan != kitchen.goal and plan_for(kitchen) == kitchen.plan
    attached = tmp_path / "task.yaml"  # what the robot node attaches to every episode it records
    attached.write_text(dump_yaml(kitchen))
    assert "plan:" in attached.read_text()
    reloaded = load_task_file(attached)
    assert dataclasses.replace(reloaded, source=kitchen.source) == kitchen
    assert plan_for(reloaded) == kitchen.plan, "an episode's task file drives the expert the same way"


def test_a_task_without_a_plan_is_done_in_goal_order_and_writes_none():
    task = get_task("pick_place_cube")
    assert task.plan == () and plan_for(task) == task.goal
    assert "plan" not in task_to_dict(task)


def test_a_plan_is_checked_like_the_goal(tmp_path):
    data = task_to_dict(get_task("kitchen"))
    data["plan"] = ["TurnOn(flat_stove_2)"]
    path = tmp_path / "bad.yaml"
    path.write_text(json.dumps(data))  # JSON is YAML
    with pytest.raises(TaskSpecError, match=r"flat_stove_2.*not a declared"):
        load_task_file(path)


def test_the_task_check_engine_reports_every_reset():
    check = check_task(get_task("stack_blocks"), 2, "distractor")
    assert [r.seed for r in check.resets] == [0, 1] and check.init_failures == 0
    assert any(name.startswith("On(distractor_0") for name in check.resets[0].init)
    assert set(check.resets[0].goal) == {str(p) for p in get_task("stack_blocks").goal}


def test_expert_check_runs_the_engine_and_prints_its_result(capsys):
    assert reel(["task", "expert-check", "pick_place_cube", "--seeds", "1", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["success_rate"] == {"pick_place_cube": 1.0}
    (run,) = report["results"]
    assert run["task"] == "pick_place_cube" and run["seed"] == 0 and run["success"] and run["steps"] > 50
