"""The simulated world: every task resets into its init predicates, restores are exact, BDDL files run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from roboreel.control.env import EnvConfig, PandaEnv
from roboreel.control.tasks.builtin import BUILTIN, SUITES
from roboreel.control.tasks.registry import get_task
from roboreel.control.tasks.sampling import LayoutError
from roboreel.control.tasks.spec import TaskSpecError
from roboreel.schemas.command import Command

DATA = Path(__file__).parent / "data" / "tasks"
SEEDS = 20


@pytest.mark.parametrize("name", list(BUILTIN))
def test_every_builtin_task_resets_into_its_init_predicates(name):
    env = PandaEnv(get_task(name))
    for seed in range(SEEDS):
        env.reset(seed)
        init = env.init_values()
        assert all(init.values()), f"{name} seed {seed}: {init}"
        assert not env.success(), f"{name} seed {seed} starts solved"
    env.close()


def test_resets_are_seeded():
    env = PandaEnv(get_task("pick_place_cube"))
    a = env.reset(3)["object/cube_1"]
    b = env.reset(4)["object/cube_1"]
    c = env.reset(3)["object/cube_1"]
    np.testing.assert_array_equal(a, c)
    assert not np.allclose(a, b)


def test_libero_bddl_example_loads_and_runs():
    task = get_task(str(DATA / "libero_open_drawer_bowl.bddl"))
    env = PandaEnv(task)
    for seed in range(SEEDS):
        env.reset(seed)
        assert all(env.init_values().values()), env.init_values()
    assert set(env.goal_values()) == {
        "Open(wooden_cabinet_1_top_region)",
        "In(akita_black_bowl_1, wooden_cabinet_1_top_region)",
    }
    # LIBERO's layouts assume its robot placement, 0.66 m behind the table's centre; built-in tasks use ours.
    base = env.model.body(env.scene.robot.base_body).id
    assert env.data.xpos[base][0] == pytest.approx(-0.66)
    assert env.base_pos[0] == pytest.approx(-0.66)
    assert PandaEnv(get_task("pick_place_cube")).base_pos[0] == pytest.approx(-0.56)


def _rollout(env: PandaEnv, steps: int, rng: np.random.Generator) -> list[np.ndarray]:
    trace = []
    for _ in range(steps):
        action = np.concatenate([rng.uniform(-0.02, 0.02, 3), rng.uniform(-0.05, 0.05, 3)])
        obs, _ = env.step(Command("ee_delta", action, float(rng.uniform(-1, 1))))
        trace.append(np.concatenate([obs["joint_pos"], obs["gripper"], obs["object/cube_1"]]))
    return trace


def test_set_state_reproduces_the_trajectory_bit_for_bit():
    env = PandaEnv(get_task("pick_place_cube"))
    env.reset(0)
    _rollout(env, 5, np.random.default_rng(1))
    saved = env.get_state()
    first = _rollout(env, 30, np.random.default_rng(2))
    _rollout(env, 10, np.random.default_rng(3))  # wander off
    env.set_state(saved)
    second = _rollout(env, 30, np.random.default_rng(2))
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)


def test_predicates_follow_the_state():
    env = PandaEnv(get_task("pick_place_cube"))
    env.reset(0)
    cube = env.model.joint("cube_1_joint").qposadr[0]
    plate = env.data.body(env.scene.parts["plate_1"].body).xpos.copy()
    env.data.qpos[cube : cube + 3] = plate + np.array([0, 0, 0.012])
    import mujoco

    mujoco.mj_forward(env.model, env.data)
    assert env.success()


def test_variants_change_the_world():
    from roboreel.control.tasks.variants import apply_variant

    task = get_task("pick_place_cube")
    wide_task, wide = apply_variant(task, EnvConfig(), "placement")
    env = PandaEnv(wide_task, wide)
    region = task.region("main_table_cube_1_region").ranges[0]
    for seed in range(5):
        pose = env.reset(seed)["object/cube_1"]
        assert not (region[0] <= pose[0] <= region[2] and region[1] <= pose[1] <= region[3])
    crowded, config = apply_variant(task, EnvConfig(), "distractor", seed=1)
    assert len(crowded.objects) == len(task.objects) + 2
    env = PandaEnv(crowded, config)
    env.reset(0)
    assert all(env.init_values().values())
    _, camera = apply_variant(task, EnvConfig(), "camera", camera_angle=0.3)
    assert camera.look.camera_jitter is not None and abs(camera.look.camera_jitter[0]) == 0.3
    with pytest.raises(ValueError, match="unknown variant"):
        apply_variant(task, EnvConfig(), "weather")


def test_unknown_task_and_impossible_layout_are_clear_errors():
    with pytest.raises(TaskSpecError, match="unknown task 'pick_place_cub'"):
        get_task("pick_place_cub")
    from dataclasses import replace

    task = get_task("stack_blocks")
    crowded = replace(task, regions=tuple(replace(r, ranges=((0.0, 0.0, 0.001, 0.001),)) for r in task.regions))
    with pytest.raises(LayoutError, match="no valid initial layout"):
        PandaEnv(crowded).reset(0)


def test_suites_have_ten_tasks_sharing_one_scene():
    for suite in ("suite_goal", "suite_object"):
        names = SUITES[suite]
        assert len(names) == 10
        scenes = {tuple(sorted(e.name for e in get_task(n).entities)) for n in names}
        assert len(scenes) == 1, suite
        assert len({tuple(map(str, get_task(n).goal)) for n in names}) == 10


def test_the_multitask_kitchen_is_three_goals_from_three_layouts_of_the_kitchens_scene():
    tasks = [get_task(n) for n in SUITES["suite_kitchen"]]
    assert len(tasks) == 9 and {tuple(sorted(e.name for e in t.entities)) for t in tasks} == {
        tuple(sorted(e.name for e in get_task("kitchen").entities))
    }
    assert len({tuple(map(str, t.goal)) for t in tasks}) == 3 and len({t.language for t in tasks}) == 3
    assert len({t.regions for t in tasks}) == 3, "one set of starting regions a layout"
    serve, kitchen = get_task("suite_kitchen/serve_l1"), get_task("kitchen")
    assert (serve.goal, serve.plan, serve.regions) == (kitchen.goal, kitchen.plan, kitchen.regions), "serve from l1"
