"""Generalisation variants of any task (LIBERO / the seed's evaluation protocol).

* ``placement``: objects start outside the regions the demonstrations used, still reachable;
* ``camera``: the fixed cameras are turned about the table by a given angle;
* ``distractor``: extra objects that no predicate mentions are added to the table;
* ``visual``: the table colour and the lighting change.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Protocol, TypeVar

import numpy as np

from .spec import Entity, Predicate, Region, TaskSpec, TaskSpecError

if TYPE_CHECKING:  # the CLI lists variants without loading MuJoCo
    from ..world.scene import Look


class VariedConfig(Protocol):
    """What a variant changes of an environment configuration (``control.env.EnvConfig`` is one): named by its
    fields, since the environment is built from tasks and ``tasks`` may not import it back."""

    @property
    def widen_placement(self) -> bool: ...

    @property
    def look(self) -> Look: ...


Config = TypeVar("Config", bound=VariedConfig)

VARIANTS = ("placement", "camera", "distractor", "visual")
DISTRACTOR_CATEGORIES = ("white_bowl", "ketchup", "yellow_book", "blue_cube", "milk", "red_coffee_mug")
DISTRACTOR_AREA = (-0.2, -0.3, 0.15, 0.3)


def apply_variant(
    task: TaskSpec,
    config: Config,
    variant: str | None,
    *,
    seed: int = 0,
    camera_angle: float = 0.26,
    distractors: int = 2,
) -> tuple[TaskSpec, Config]:
    """The task and environment configuration for ``variant`` (None: unchanged)."""
    if variant is None:
        return task, config
    rng = np.random.default_rng(seed)
    if variant == "placement":
        return task, replace(config, widen_placement=True)
    if variant == "camera":
        sign = rng.choice([-1.0, 1.0])
        return task, replace(config, look=replace(config.look, camera_jitter=(sign * camera_angle, 0.0)))
    if variant == "visual":
        colour = (*(float(c) for c in rng.uniform(0.2, 0.9, 3)), 1.0)
        look = replace(config.look, table_rgba=colour, light_diffuse=float(rng.uniform(0.35, 1.0)))
        return task, replace(config, look=look)
    if variant == "distractor":
        return _with_distractors(task, rng, distractors), config
    raise TaskSpecError(f"unknown variant {variant!r}; variants: {', '.join(VARIANTS)}")


def _with_distractors(task: TaskSpec, rng: np.random.Generator, count: int) -> TaskSpec:
    table = next(f.name for f in task.fixtures if "table" in f.category)
    chosen = rng.choice(DISTRACTOR_CATEGORIES, size=count, replace=False)
    objects, regions, init = list(task.objects), list(task.regions), list(task.init)
    for i, category in enumerate(chosen):
        name = f"distractor_{i}"
        objects.append(Entity(name, str(category)))
        region = Region(f"{table}_{name}_region", table, f"{name}_region", (DISTRACTOR_AREA,), ((-np.pi, np.pi),))
        regions.append(region)
        init.append(Predicate("On", (name, region.name)))
    return replace(task, objects=tuple(objects), regions=tuple(regions), init=tuple(init))
