"""Scripted experts solve their tasks (>= 95%), differ between seeds, and act through the policy interface.

The full 100-seed measurement is `reel task expert-check NAME` (quoted in the issue notes); here each
core task (kitchen included) runs 20 seeds, each suite task 5 and LIBERO's drawer example 10, to keep the
suite inside its time budget.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from roboreel.control.env import PandaEnv
from roboreel.control.experts import room
from roboreel.control.experts.planner import ScriptedExpert, plan_for, run_expert
from roboreel.control.tasks.builtin import SUITES
from roboreel.control.tasks.predicates import resting_point
from roboreel.control.tasks.registry import get_task
from roboreel.schemas.command import Command

CORE = ["pick_place_cube", "stack_blocks", "bowl_on_plate", "open_drawer", "close_drawer", "kitchen"]
LIBERO_DRAWER = Path(__file__).parent / "data" / "tasks" / "libero_open_drawer_bowl.bddl"
#: The multitask kitchen's layouts other than kitchen's own, with its whole plan (the other goals are parts of it).
SUITE_TASKS = SUITES["suite_goal"] + SUITES["suite_object"] + ["suite_kitchen/serve_l2", "suite_kitchen/serve_l3"]


def _rate(name: str | Path, seeds: range) -> tuple[float, list]:
    env = PandaEnv(get_task(name))
    results = [run_expert(env, seed) for seed in seeds]
    env.close()
    return sum(r.success for r in results) / len(results), [r for r in results if not r.success]


@pytest.mark.parametrize("name", CORE)
def test_core_task_experts_reach_95_percent(name):
    rate, failures = _rate(name, range(20))
    assert rate >= 0.95, f"{name}: {rate:.0%}, failures: {failures}"


@pytest.mark.parametrize("name", SUITE_TASKS)
def test_suite_task_experts_succeed(name):
    """A smoke bar (one failure in five allowed): the 95% over 100 seeds is measured by `reel task expert-check`."""
    rate, failures = _rate(name, range(5))
    assert rate >= 0.8, f"{name}: {failures}"


def test_libero_drawer_example_expert_opens_the_drawer_and_puts_the_bowl_in():
    """Not a built-in task: held to 85% here (18/20 over seeds 0-19 when measured), not the 95% of built-ins."""
    rate, failures = _rate(LIBERO_DRAWER, range(10))
    assert rate >= 0.85, f"{rate:.0%}, failures: {failures}"


def test_the_door_skill_closes_liberos_microwave_by_pushing_its_face_round_the_hinge():
    """LIBERO's KITCHEN_SCENE6 (its file, from the ``libero`` package): the door starts open; 10 of 10 when measured."""
    rate, failures = _rate("libero_90/KITCHEN_SCENE6_close_the_microwave", range(5))
    assert rate >= 0.8, f"{rate:.0%}, failures: {failures}"


def test_a_pan_whose_handle_points_out_of_reach_is_taken_by_its_rim():
    """LIBERO's KITCHEN_SCENE9: the frying pan's handle points across the table, beyond the arm's reach (it was
    0 of 5, "not lifted"); taken by its near rim, 8 of 8 when measured."""
    rate, failures = _rate("libero_90/KITCHEN_SCENE9_turn_on_the_stove_and_put_the_frying_pan_on_it", range(4))
    assert rate >= 0.75, f"{rate:.0%}, failures: {failures}"


def test_a_bowl_the_pulled_out_drawer_would_cover_is_moved_aside_first():
    """LIBERO-Goal's bowl stands in front of the cabinet, under where the top drawer slides out (0 of 20, "not
    lifted", when the drawer was opened first); moved aside, then put in, 6 of 6 when measured."""
    task = get_task("libero_goal/open_the_top_drawer_and_put_the_bowl_inside")
    looking, plain = PandaEnv(task), PandaEnv(task)
    looking.reset(0), plain.reset(0)
    ctx = ScriptedExpert(looking, np.random.default_rng(0)).ctx
    bowl = looking.scene.parts["akita_black_bowl_1"]
    drawer = looking.scene.parts["wooden_cabinet_1"].articulations["top_region"]
    assert room.covered_when_open(ctx, bowl, drawer)
    spot = room.spot_clear_of(ctx, bowl, drawer)
    x0, y0, x1, y1 = spot.boxes[0]
    centre = resting_point(looking.model, looking.data, looking.scene.parts, spot, ((x0 + x1) / 2, (y0 + y1) / 2))
    with room.drawer_out(ctx, drawer):  # the spot is clear of the pulled-out drawer
        assert ctx.open_above(centre + np.array([0.0, 0.0, 0.01]), bowl)
    # the looks slid the drawer out in the kinematics only: the simulation goes on exactly as without them
    for env in (looking, plain):
        for _ in range(3):
            env.step(Command("ee_delta", np.zeros(6), -1.0))
    assert np.array_equal(looking.get_state().mujoco, plain.get_state().mujoco)
    looking.close(), plain.close()
    rate, failures = _rate("libero_goal/open_the_top_drawer_and_put_the_bowl_inside", range(3))
    assert rate >= 2 / 3, f"{rate:.0%}, failures: {failures}"


def test_a_heavy_bottle_that_sags_the_servos_still_rises_over_the_cabinet():
    """LIBERO-Goal's 0.6 kg wine bottle, held by its neck, sagged the TCP further than a step: the rise over the
    cabinet stalled (50% of 20, "ran out of steps"); integrating the stalled error, 7 of 8 when measured."""
    rate, failures = _rate("libero_goal/put_the_wine_bottle_on_top_of_the_cabinet", range(4))
    assert rate >= 0.75, f"{rate:.0%}, failures: {failures}"


def test_a_bottle_laid_on_the_wine_racks_rails_is_on_the_rack():
    """LIBERO-Goal's rack: the bottle laid in its cradle rests its bottom centre a radius above the rails, which
    the rack's region now reaches (0 of 20 before); 5 of 6 when measured, the other rolled off."""
    rate, failures = _rate("libero_goal/put_the_wine_bottle_on_the_rack", range(3))
    assert rate >= 2 / 3, f"{rate:.0%}, failures: {failures}"


def test_a_can_where_the_hand_must_come_down_for_a_carton_is_set_aside_first():
    """LIBERO-Object seed 1: the cream cheese fits the fingers across its short faces only, and the hand, 21 cm long
    that way, came down on the tomato sauce beside it ("not lifted"; 60% of 20). The can is set aside first, unless
    the task is about it."""
    env = PandaEnv(get_task("libero_object/pick_up_the_cream_cheese_and_place_it_in_the_basket"))
    env.reset(1)
    expert = ScriptedExpert(env, np.random.default_rng(0))
    cheese = env.scene.parts["cream_cheese_1"]
    assert expert.pick_place.blocker(cheese, None, keep=()).name == "tomato_sauce_1"
    assert expert.pick_place.blocker(cheese, None, keep=("tomato_sauce_1",)) is None
    assert expert.pick_place.blocker(env.scene.parts["alphabet_soup_1"], None, keep=()) is None
    env.close()
    rate, failures = _rate("libero_object/pick_up_the_cream_cheese_and_place_it_in_the_basket", [1, 4])
    assert rate == 1.0, f"{rate:.0%}, failures: {failures}"


def test_what_goes_in_a_drawer_goes_in_before_the_drawer_is_closed():
    """LIBERO-10's KITCHEN_SCENE4 lists Close before In; done in that order, the drawer would be shut on nothing."""
    task = get_task("libero_10/KITCHEN_SCENE4_put_the_black_bowl_in_the_bottom_drawer_of_the_cabinet_and_close_it")
    assert [p.name for p in task.goal] == ["Close", "In"]
    assert [str(p) for p in plan_for(task)] == [str(task.goal[1]), str(task.goal[0])]
    kitchen = get_task("kitchen")
    assert plan_for(kitchen) == kitchen.plan


def test_what_something_is_stacked_on_is_moved_first():
    """LIBERO-90's LIVING_ROOM_SCENE4 stacks one bowl on the other, then puts the other in the tray: a bowl with
    another nested in it has no rim left to take (0 of 5 in that order); tray first, 3 of 4 when measured."""
    name = "libero_90/LIVING_ROOM_SCENE4_stack_the_left_bowl_on_the_right_bowl_and_place_them_in_the_tray"
    task = get_task(name)
    assert [str(p) for p in plan_for(task)] == [str(task.goal[1]), str(task.goal[0])]
    rate, failures = _rate(name, [0, 2])
    assert rate == 1.0, f"{rate:.0%}, failures: {failures}"


def test_two_moka_pots_put_on_one_burner_stand_side_by_side():
    """LIBERO-10's KITCHEN_SCENE8: the first pot goes to the burner's near corner, leaving room, and the second to
    the point farthest from it (0 of 20 when both went to the centre and the second tipped on the first); 10 of 10
    when measured."""
    rate, failures = _rate("libero_10/KITCHEN_SCENE8_put_both_moka_pots_on_the_stove", range(3))
    assert rate >= 2 / 3, f"{rate:.0%}, failures: {failures}"


def test_demonstrations_differ_between_seeds_and_use_the_policy_action_space():
    env = PandaEnv(get_task("pick_place_cube"))
    traces = []
    for seed in (0, 1):
        actions: list[tuple[str, np.ndarray]] = []

        def record(cmd, obs, info, actions=actions) -> None:
            actions.append((cmd.space, cmd.values.copy()))

        run_expert(env, seed, on_step=record)
        assert {space for space, _ in actions} == {"ee_delta"}
        traces.append(np.array([v for _, v in actions]))
    assert traces[0].shape != traces[1].shape or not np.allclose(traces[0], traces[1])


def test_a_carried_carton_passes_over_the_basket_wall():
    """A level carry follows its straight path: aimed at the goal alone, the servoed hand sank 5 cm over a
    50 cm traverse and dragged the tomato sauce into the basket's wall (seed 5 failed so). While the carton
    travels toward the basket, its bottom stays above the wall until it is over the inside."""
    env = PandaEnv(get_task("suite_object/pick_tomato_sauce"))
    carton = env.model.body(env.scene.parts["tomato_sauce_1"].body).id
    basket = env.scene.parts["basket_1"]
    inside = env.model.site("basket_1_contain_region").id
    clearances: list[float] = []

    def watch(cmd, obs, info) -> None:
        pos = env.data.xpos[carton]
        centre, half = env.data.site_xpos[inside][:2], env.model.site_size[inside][:2]
        wall_top = float(env.data.xpos[env.model.body(basket.body).id][2]) + basket.height
        gap = np.abs(pos[:2] - centre) - half  # > 0 outside the inside along that axis
        if cmd.gripper > 0 and pos[2] > 0.85 and (gap > 0).any() and (gap < 0.05).all():  # carried, at the wall
            clearances.append(float(pos[2]) - wall_top)

    result = run_expert(env, 5, on_step=watch)
    env.close()
    assert result.success, result.failure
    assert clearances, "the carton never came near the basket's wall"
    assert min(clearances) > 0.0, f"the carton's bottom went {-min(clearances):.3f} m below the wall's top"


def test_a_cube_beside_a_bowl_is_gripped_across_the_faces_that_keep_the_fingers_off_it():
    """Seed 20 of put_cube_on_plate stands the bowl's rim 4 cm from the cube, where the hinted grasp opened a
    finger onto it; a square block may be turned a quarter."""
    env = PandaEnv(get_task("suite_goal/put_cube_on_plate"))
    result = run_expert(env, 20)
    env.close()
    assert result.success, result.failure
