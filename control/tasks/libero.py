"""LIBERO's five suites by name: ``libero_goal/put_the_bowl_on_the_plate`` is that suite's BDDL file.

Researchers have LIBERO's 130 task files already (a checkout, or the ``libero`` package, which ships them under
``libero/libero/bddl_files/<suite>/``), so we read theirs rather than ship copies. They are found in a folder
given by ``--libero DIR`` or ``ROBOREEL_LIBERO`` (a LIBERO checkout or its ``bddl_files`` folder), else in an
installed ``libero`` package, found without importing it (its ``__init__`` needs robosuite). A suite's order is
LIBERO's benchmark order (``libero/libero/benchmark``, task order 0); ``libero_90``'s is its files' sorted names.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os
from pathlib import Path

from .bddl import load_bddl
from .builtin import SUITE_OBJECTS
from .spec import TaskSpec, TaskSpecError

ENV_VAR = "ROBOREEL_LIBERO"
HOW_TO_GET = (
    "get them with `pip install --no-deps libero==0.1.1` (the files alone, without robosuite), "
    f"or point --libero DIR or {ENV_VAR} at a LIBERO checkout"
)

_BOWL_ON_PLATE = "pick_up_the_black_bowl_{}_and_place_it_on_the_plate"
_IN_BASKET = "pick_up_the_{}_and_place_it_in_the_basket"

#: The ten-task suites in LIBERO's order; ``libero_90`` is every file of its folder, sorted.
ORDER: dict[str, tuple[str, ...]] = {
    "libero_spatial": tuple(
        _BOWL_ON_PLATE.format(where)
        for where in (
            "between_the_plate_and_the_ramekin",
            "next_to_the_ramekin",
            "from_table_center",
            "on_the_cookie_box",
            "in_the_top_drawer_of_the_wooden_cabinet",
            "on_the_ramekin",
            "next_to_the_cookie_box",
            "on_the_stove",
            "next_to_the_plate",
            "on_the_wooden_cabinet",
        )
    ),
    # the ten objects of our suite_object, which is built after it, in LIBERO's order
    "libero_object": tuple(_IN_BASKET.format(thing) for thing in SUITE_OBJECTS),
    "libero_goal": (
        "open_the_middle_drawer_of_the_cabinet",
        "put_the_bowl_on_the_stove",
        "put_the_wine_bottle_on_top_of_the_cabinet",
        "open_the_top_drawer_and_put_the_bowl_inside",
        "put_the_bowl_on_top_of_the_cabinet",
        "push_the_plate_to_the_front_of_the_stove",
        "put_the_cream_cheese_in_the_bowl",
        "turn_on_the_stove",
        "put_the_bowl_on_the_plate",
        "put_the_wine_bottle_on_the_rack",
    ),
    "libero_10": (
        "LIVING_ROOM_SCENE2_put_both_the_alphabet_soup_and_the_tomato_sauce_in_the_basket",
        "LIVING_ROOM_SCENE2_put_both_the_cream_cheese_box_and_the_butter_in_the_basket",
        "KITCHEN_SCENE3_turn_on_the_stove_and_put_the_moka_pot_on_it",
        "KITCHEN_SCENE4_put_the_black_bowl_in_the_bottom_drawer_of_the_cabinet_and_close_it",
        "LIVING_ROOM_SCENE5_put_the_white_mug_on_the_left_plate_and_put_the_yellow_and_white_mug_on_the_right_plate",
        "STUDY_SCENE1_pick_up_the_book_and_place_it_in_the_back_compartment_of_the_caddy",
        "LIVING_ROOM_SCENE6_put_the_white_mug_on_the_plate_and_put_the_chocolate_pudding_to_the_right_of_the_plate",
        "LIVING_ROOM_SCENE1_put_both_the_alphabet_soup_and_the_cream_cheese_box_in_the_basket",
        "KITCHEN_SCENE8_put_both_moka_pots_on_the_stove",
        "KITCHEN_SCENE6_put_the_yellow_and_white_mug_in_the_microwave_and_close_it",
    ),
}
#: LIBERO's suites, in the order its benchmark lists them.
SUITES: tuple[str, ...] = ("libero_spatial", "libero_object", "libero_goal", "libero_90", "libero_10")


def is_libero_name(name: str) -> bool:
    """Whether ``name`` is a LIBERO suite or ``<suite>/<task>`` (it may still name no file)."""
    return name.split("/", 1)[0] in SUITES


def bddl_root(folder: str | Path | None = None) -> Path:
    """The folder holding the suites' folders: ``folder``, else ``$ROBOREEL_LIBERO``, else the installed package."""
    given = folder if folder is not None else os.environ.get(ENV_VAR)
    if given:
        path = Path(given).expanduser()
        for root in (
            path,
            path / "bddl_files",
            path / "libero" / "bddl_files",
            path / "libero" / "libero" / "bddl_files",
        ):
            if (root / "libero_goal").is_dir():
                return root
        origin = "--libero / " + ENV_VAR if folder is None else "--libero"
        raise TaskSpecError(
            f"{path} ({origin}) holds no LIBERO task files (no libero_goal/ folder in it); {HOW_TO_GET}"
        )
    spec = importlib.util.find_spec("libero")  # top level only: nothing of the package runs
    for location in (spec.submodule_search_locations or []) if spec is not None else []:
        root = Path(location) / "libero" / "bddl_files"
        if root.is_dir():
            return root
    raise TaskSpecError(f"LIBERO's task files are not installed (no `libero` package, no {ENV_VAR}); {HOW_TO_GET}")


def suite_task_names(suite: str, folder: str | Path | None = None) -> list[str]:
    """The suite's task names, ``<suite>/<file stem>``, in LIBERO's order."""
    if suite not in SUITES:
        raise TaskSpecError(f"unknown LIBERO suite {suite!r}; LIBERO's suites: {', '.join(SUITES)}")
    stems = ORDER.get(suite) or tuple(sorted(p.stem for p in (bddl_root(folder) / suite).glob("*.bddl")))
    return [f"{suite}/{stem}" for stem in stems]


def load_libero_task(name: str, folder: str | Path | None = None) -> TaskSpec:
    """The task ``<suite>/<file stem>`` names, renamed so: LIBERO's problem names (``LIBERO_Tabletop_Manipulation``)
    say nothing of the task, and episodes, tables and checks are keyed by the task's name."""
    suite, _, stem = name.partition("/")
    path = bddl_root(folder) / suite / f"{stem}.bddl"
    if not path.is_file():
        known = [n.split("/", 1)[1] for n in suite_task_names(suite, folder)] if suite in SUITES else []
        close = [k for k in known if stem and stem.lower() in k.lower()][:3]
        hint = f"; did you mean {', '.join(f'{suite}/{k}' for k in close)}?" if close else ""
        raise TaskSpecError(f"no LIBERO task {name!r} ({path} does not exist){hint} `reel task list --suite {suite}`")
    spec = load_bddl(path)
    return dataclasses.replace(spec, name=name, extra={**spec.extra, "problem": spec.name})
