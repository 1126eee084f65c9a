"""roboreel's built-in tasks: single skills, a long-horizon kitchen, and two lifelong suites.

Coordinates are metres on the main table's top, relative to its centre (x away from the
robot, whose base stands 0.56 m behind the centre; y to the robot's left). Every region
stays inside the Panda's comfortable reach. The suites follow LIBERO: ``suite_goal``
keeps one fixed layout and changes the goal; ``suite_object`` keeps one scene and
changes which object goes into the basket.
"""

from __future__ import annotations

from collections.abc import Callable

from .spec import Entity, Predicate, Region, TaskSpec

TABLE = "main_table"
Box = tuple[float, float, float, float]


def _region(local: str, box: Box, yaw: tuple[float, float] = (0.0, 0.0), target: str = TABLE) -> Region:
    return Region(f"{target}_{local}", target, local, (box,), (yaw,))


def _p(name: str, *args: str) -> Predicate:
    return Predicate(name, args)


def _task(
    name: str,
    language: str,
    objects: dict[str, str],
    fixtures: dict[str, str],
    regions: list[Region],
    init: list[Predicate],
    goal: list[Predicate],
    interest: tuple[str, ...] = (),
    plan: tuple[Predicate, ...] = (),
) -> TaskSpec:
    return TaskSpec(
        name=name,
        language=language,
        fixtures=(Entity(TABLE, "table"), *(Entity(n, c) for n, c in fixtures.items())),
        objects=tuple(Entity(n, c) for n, c in objects.items()),
        regions=tuple(regions),
        objects_of_interest=interest or tuple(objects),
        init=tuple(init),
        goal=tuple(goal),
        source="builtin",
        plan=plan,
    )


def _on_table(name: str) -> Predicate:
    return _p("On", name, f"{TABLE}_{name}_region")


def pick_place_cube() -> TaskSpec:
    return _task(
        "pick_place_cube",
        "put the red cube on the plate",
        {"cube_1": "red_cube", "plate_1": "plate"},
        {},
        [
            _region("cube_1_region", (-0.12, -0.18, -0.02, -0.06), (-0.8, 0.8)),
            _region("plate_1_region", (-0.05, 0.08, 0.05, 0.16)),
        ],
        [_on_table("cube_1"), _on_table("plate_1")],
        [_p("On", "cube_1", "plate_1")],
    )


def stack_blocks() -> TaskSpec:
    return _task(
        "stack_blocks",
        "stack the red block on the green block",
        {"red_block_1": "red_cube", "green_block_1": "green_cube"},
        {},
        [
            _region("red_block_1_region", (-0.12, -0.16, -0.02, -0.06), (-0.8, 0.8)),
            _region("green_block_1_region", (-0.06, 0.05, 0.04, 0.14), (-0.8, 0.8)),
        ],
        [_on_table("red_block_1"), _on_table("green_block_1")],
        [_p("On", "red_block_1", "green_block_1")],
    )


def bowl_on_plate() -> TaskSpec:
    return _task(
        "bowl_on_plate",
        "put the black bowl on the plate",
        {"akita_black_bowl_1": "akita_black_bowl", "plate_1": "plate"},
        {},
        [
            _region("akita_black_bowl_1_region", (-0.12, -0.18, -0.04, -0.08)),
            _region("plate_1_region", (-0.04, 0.08, 0.04, 0.16)),
        ],
        [_on_table("akita_black_bowl_1"), _on_table("plate_1")],
        [_p("On", "akita_black_bowl_1", "plate_1")],
    )


CABINET_REGION = _region("wooden_cabinet_1_region", (0.14, -0.26, 0.16, -0.24), (3.14159, 3.14159))


def _cabinet_task(name: str, language: str, init_open: bool) -> TaskSpec:
    drawer = "wooden_cabinet_1_top_region"
    drawer_region = Region(drawer, "wooden_cabinet_1", "top_region")
    init = [_on_table("wooden_cabinet_1")] + ([_p("Open", drawer)] if init_open else [_p("Close", drawer)])
    goal = [_p("Close", drawer)] if init_open else [_p("Open", drawer)]
    return _task(
        name,
        language,
        {},
        {"wooden_cabinet_1": "cabinet"},
        [CABINET_REGION, drawer_region],
        init,
        goal,
        interest=("wooden_cabinet_1",),
    )


def open_drawer() -> TaskSpec:
    return _cabinet_task("open_drawer", "open the top drawer of the cabinet", init_open=False)


def close_drawer() -> TaskSpec:
    return _cabinet_task("close_drawer", "close the top drawer of the cabinet", init_open=True)


_STOVE, _POT, _FOOD = "flat_stove_1", "pot_1", "butter_1"
_ON_STOVE = _p("On", _POT, f"{_STOVE}_cook_region")
_SERVED = _p("On", _POT, f"{TABLE}_serving_region")
#: Where the pot and the butter start (x_min, y_min, x_max, y_max on the table), by layout: ``kitchen``'s, the
#: butter nearer the middle, and the pot nearer the serving area with the butter behind it. The pot's handle faces
#: the robot: on the stove an outward handle would sit beyond the Panda's reach.
KITCHEN_LAYOUTS: dict[str, tuple[Box, Box]] = {
    "l1": ((-0.13, 0.15, -0.11, 0.17), (-0.2, -0.14, -0.16, -0.1)),
    "l2": ((-0.13, 0.15, -0.11, 0.17), (-0.08, -0.05, -0.04, -0.01)),
    "l3": ((-0.08, 0.16, -0.06, 0.18), (-0.2, 0.0, -0.16, 0.04)),
}
#: The kitchen's goals, each a final state reached through a plan the expert follows: (language, goal, plan).
KITCHEN_GOALS: dict[str, tuple[str, tuple[Predicate, ...], tuple[Predicate, ...]]] = {
    "serve": (
        "turn on the stove, put the pot on it, put the butter in the pot, "
        "move the pot to the serving area and turn off the stove",
        (_p("In", _FOOD, _POT), _SERVED, _p("TurnOff", _STOVE)),
        (_p("TurnOn", _STOVE), _ON_STOVE, _p("In", _FOOD, _POT), _SERVED, _p("TurnOff", _STOVE)),
    ),
    "cook": (
        "turn on the stove, put the pot on it and put the butter in the pot",
        (_p("TurnOn", _STOVE), _ON_STOVE, _p("In", _FOOD, _POT)),
        (_p("TurnOn", _STOVE), _ON_STOVE, _p("In", _FOOD, _POT)),
    ),
    "plate": (
        "put the butter in the pot and move the pot to the serving area",
        (_p("In", _FOOD, _POT), _SERVED),
        (_p("In", _FOOD, _POT), _SERVED),
    ),
}


def kitchen_task(goal: str = "serve", layout: str = "l1", name: str = "") -> TaskSpec:
    """A kitchen goal from one of its layouts: the stove, the pot and the butter, the serving area. ``kitchen`` is
    the five-step ``serve`` from ``l1``; the multitask kitchen (``suite_kitchen``) is every goal from every layout,
    which share their skills."""
    language, final, plan = KITCHEN_GOALS[goal]
    pot_box, food_box = KITCHEN_LAYOUTS[layout]
    return _task(
        name or f"suite_kitchen/{goal}_{layout}",
        language,
        {_POT: "pot", _FOOD: "butter"},
        {_STOVE: "stove"},
        [
            _region("flat_stove_1_region", (0.04, -0.23, 0.06, -0.21), (3.14159, 3.14159)),
            _region("pot_1_region", pot_box, (2.94, 3.34)),
            _region("butter_1_region", food_box, (-0.5, 0.5)),
            _region("serving_region", (0.06, 0.12, 0.12, 0.2)),
            Region("flat_stove_1_cook_region", _STOVE, "cook_region"),
        ],
        [_on_table(_STOVE), _on_table(_POT), _on_table(_FOOD), _p("TurnOff", _STOVE)],
        list(final),
        interest=(_STOVE, _POT, _FOOD),
        plan=plan,  # the goal is the final state; the expert follows the seed's sequence to it
    )


def kitchen() -> TaskSpec:
    """Turn the stove on, cook the ingredient in the pot, serve it, turn the stove off."""
    return kitchen_task("serve", "l1", name="kitchen")


# --- suite_goal: one fixed layout, ten goals ---------------------------------------------
_GOAL_OBJECTS = {
    "akita_black_bowl_1": "akita_black_bowl",
    "plate_1": "plate",
    "red_cube_1": "red_cube",
    "porcelain_mug_1": "porcelain_mug",
    "basket_1": "basket",
}
_GOAL_FIXTURES = {"wooden_cabinet_1": "cabinet", "flat_stove_1": "stove"}
_GOAL_REGIONS = [
    _region("akita_black_bowl_1_region", (-0.125, -0.155, -0.115, -0.145)),
    _region("plate_1_region", (-0.195, 0.035, -0.185, 0.045)),
    _region("red_cube_1_region", (-0.045, -0.085, -0.035, -0.075), (-0.2, 0.2)),
    _region("porcelain_mug_1_region", (-0.225, -0.305, -0.215, -0.295)),
    _region("basket_1_region", (-0.165, 0.335, -0.155, 0.345)),
    _region("wooden_cabinet_1_region", (0.145, -0.375, 0.155, -0.365), (3.14159, 3.14159)),
    _region("flat_stove_1_region", (0.125, 0.115, 0.135, 0.125), (3.14159, 3.14159)),
    _region("serving_region", (0.06, 0.3, 0.14, 0.38)),
    Region("wooden_cabinet_1_top_region", "wooden_cabinet_1", "top_region"),
    Region("wooden_cabinet_1_top_side", "wooden_cabinet_1", "top_side"),
    Region("flat_stove_1_cook_region", "flat_stove_1", "cook_region"),
    Region("basket_1_contain_region", "basket_1", "contain_region"),
]
SUITE_GOAL_GOALS = {
    "put_bowl_on_plate": ("put the black bowl on the plate", [_p("On", "akita_black_bowl_1", "plate_1")]),
    "put_cube_on_plate": ("put the red cube on the plate", [_p("On", "red_cube_1", "plate_1")]),
    "put_cube_in_basket": ("put the red cube in the basket", [_p("In", "red_cube_1", "basket_1_contain_region")]),
    "put_mug_on_plate": ("put the mug on the plate", [_p("On", "porcelain_mug_1", "plate_1")]),
    "put_bowl_in_basket": (
        "put the black bowl in the basket",
        [_p("In", "akita_black_bowl_1", "basket_1_contain_region")],
    ),
    "open_top_drawer": ("open the top drawer of the cabinet", [_p("Open", "wooden_cabinet_1_top_region")]),
    "turn_on_stove": ("turn on the stove", [_p("TurnOn", "flat_stove_1")]),
    "put_cube_on_stove": ("put the red cube on the stove", [_p("On", "red_cube_1", "flat_stove_1_cook_region")]),
    "put_mug_in_serving_area": (
        "move the mug to the serving area",
        [_p("On", "porcelain_mug_1", f"{TABLE}_serving_region")],
    ),
    "put_bowl_on_stove": (
        "put the black bowl on the stove",
        [_p("On", "akita_black_bowl_1", "flat_stove_1_cook_region")],
    ),
}


def _suite_goal_task(key: str) -> TaskSpec:
    language, goal = SUITE_GOAL_GOALS[key]
    init = [_on_table(n) for n in (*_GOAL_OBJECTS, *_GOAL_FIXTURES)]
    init += [_p("Close", "wooden_cabinet_1_top_region"), _p("TurnOff", "flat_stove_1")]
    return _task(f"suite_goal/{key}", language, _GOAL_OBJECTS, _GOAL_FIXTURES, _GOAL_REGIONS, init, goal)


# --- suite_object: one scene, ten objects to put into the basket ---------------------------
SUITE_OBJECTS = (
    "alphabet_soup",
    "cream_cheese",
    "salad_dressing",
    "bbq_sauce",
    "ketchup",
    "tomato_sauce",
    "butter",
    "milk",
    "chocolate_pudding",
    "orange_juice",
)
# Three columns, four rows, 13 cm apart: the widest carton clears its neighbours and the fingers fit between.
# Objects turned about 45 degrees: a top-down hand is 20 cm long across its fingers, and along the grid's
# diagonals its neighbours are 18 cm away instead of 13.
GRID_YAW = (0.6, 1.0)
_GRID = [(-0.2 + 0.13 * (i % 3), -0.32 + 0.13 * (i // 3)) for i in range(10)]


def _suite_object_task(category: str) -> TaskSpec:
    objects = {f"{c}_1": c for c in SUITE_OBJECTS} | {"basket_1": "basket"}
    regions = [
        _region(f"{c}_1_region", (x - 0.003, y - 0.003, x + 0.003, y + 0.003), GRID_YAW)
        for c, (x, y) in zip(SUITE_OBJECTS, _GRID, strict=True)
    ]
    regions += [
        _region("basket_1_region", (-0.105, 0.295, -0.095, 0.305)),
        Region("basket_1_contain_region", "basket_1", "contain_region"),
    ]
    init = [_on_table(n) for n in objects]
    goal = [_p("In", f"{category}_1", "basket_1_contain_region")]
    return _task(
        f"suite_object/pick_{category}",
        f"pick up the {category.replace('_', ' ')} and place it in the basket",
        objects,
        {},
        regions,
        init,
        goal,
        interest=(f"{category}_1", "basket_1"),
    )


BUILTIN: dict[str, Callable[[], TaskSpec]] = {
    "pick_place_cube": pick_place_cube,
    "stack_blocks": stack_blocks,
    "bowl_on_plate": bowl_on_plate,
    "open_drawer": open_drawer,
    "close_drawer": close_drawer,
    "kitchen": kitchen,
}
SUITES: dict[str, list[str]] = {
    "suite_goal": [f"suite_goal/{k}" for k in SUITE_GOAL_GOALS],
    "suite_object": [f"suite_object/pick_{c}" for c in SUITE_OBJECTS],
    "suite_kitchen": [f"suite_kitchen/{g}_{layout}" for g in KITCHEN_GOALS for layout in KITCHEN_LAYOUTS],
}
for _key in SUITE_GOAL_GOALS:
    BUILTIN[f"suite_goal/{_key}"] = lambda k=_key: _suite_goal_task(k)
for _category in SUITE_OBJECTS:
    BUILTIN[f"suite_object/pick_{_category}"] = lambda c=_category: _suite_object_task(c)
for _goal in KITCHEN_GOALS:
    for _layout in KITCHEN_LAYOUTS:
        BUILTIN[f"suite_kitchen/{_goal}_{_layout}"] = lambda g=_goal, la=_layout: kitchen_task(g, la)
