"""The layout sampler is no stricter than LIBERO's: parts meet where their bases do, not where discs around them do."""

from __future__ import annotations

import pytest

from roboreel.control.env import PandaEnv
from roboreel.control.tasks.loader import task_from_dict
from roboreel.control.tasks.sampling import LayoutError


def _task(regions: dict[str, tuple[float, float]], objects: dict[str, str]) -> dict:
    """A cabinet at the table's centre and objects in 2 mm regions centred on ``regions``' points (as LIBERO's)."""
    boxes = {f"{name}_region": [[x - 0.001, y - 0.001, x + 0.001, y + 0.001]] for name, (x, y) in regions.items()}
    return {
        "name": "beside",
        "language": "nothing to do",
        "fixtures": {"main_table": "table", "wooden_cabinet_1": "cabinet"},
        "objects": objects,
        "regions": {
            "cabinet_region": {"target": "main_table", "ranges": [[-0.001, -0.001, 0.001, 0.001]]},
            "top_region": {"target": "wooden_cabinet_1"},
            **{local: {"target": "main_table", "ranges": box} for local, box in boxes.items()},
        },
        "init": [
            "On(wooden_cabinet_1, main_table_cabinet_region)",
            *(f"On({name}, main_table_{name}_region)" for name in regions),
        ],
        "goal": ["Open(wooden_cabinet_1_top_region)"],
    }


def _reset_all(data: dict, seeds: int = 5) -> None:
    env = PandaEnv(task_from_dict(data, "test"))
    try:
        for seed in range(seeds):
            env.reset(seed)
            assert all(env.init_values().values())
    finally:
        env.close()


def test_a_bowl_beside_a_cabinet_side_fits_where_the_disc_around_the_cabinet_would_refuse_it():
    # 5.5 cm off the cabinet's side (the 9.6 cm bowl's radius is 5 cm), 24 cm from its centre: inside the disc
    _reset_all(_task({"akita_black_bowl_1": (-0.12, 0.205)}, {"akita_black_bowl_1": "akita_black_bowl"}))
    with pytest.raises(LayoutError, match="akita_black_bowl_1 found no free spot"):
        _reset_all(_task({"akita_black_bowl_1": (0.0, 0.19)}, {"akita_black_bowl_1": "akita_black_bowl"}), 1)


def test_two_cartons_side_by_side_fit_as_boxes_and_not_on_top_of_each_other():
    butter = {"butter_1": "butter", "butter_2": "butter"}  # 9 x 4.5 cm, long side along x
    _reset_all(_task({"butter_1": (-0.25, 0.30), "butter_2": (-0.25, 0.35)}, butter))  # 5 cm apart across
    with pytest.raises(LayoutError, match="butter_2 found no free spot"):
        _reset_all(_task({"butter_1": (-0.25, 0.30), "butter_2": (-0.20, 0.30)}, butter), 1)  # 5 cm along
