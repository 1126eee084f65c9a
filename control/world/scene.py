"""Composing a task's scene: floor, robot, fixtures, objects, cameras and lights, with MjSpec.

The scene is compiled once per environment; resets move fixtures (mocap bodies) and
objects (free joints) to sampled poses, so a reset never recompiles. The MJCF of the
compiled scene is kept, to be attached to episodes so they can be re-simulated.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np

from . import catalog
from .cameras import add_cameras
from .parts import Part
from .robot import RobotNames, add_panda

TABLE_TOP = 0.80
ROBOT_X = -0.56  # the robot base's default x from the main table's centre (TaskSpec.robot_x overrides it)
PHYSICS_DT = 0.002


class Named(Protocol):
    @property
    def name(self) -> str: ...

    @property
    def category(self) -> str: ...


class SceneSpec(Protocol):
    """What a scene is composed from: a task spec (``control.tasks.spec.TaskSpec``) is one. Named by its fields
    because ``world`` lies below ``tasks`` (the tasks' predicates and samplers read world parts) and may not import
    it back."""

    @property
    def name(self) -> str: ...

    @property
    def robot_x(self) -> float | None: ...

    @property
    def fixtures(self) -> Sequence[Named]: ...

    @property
    def entities(self) -> Sequence[Named]: ...


@dataclass(frozen=True)
class Look:
    """What the ``visual`` and ``camera`` variants change."""

    table_rgba: tuple[float, float, float, float] | None = None
    light_diffuse: float = 0.7
    camera_jitter: tuple[float, float] | None = None  # (yaw rad, height m) around the table centre


@dataclass
class Scene:
    model: mujoco.MjModel
    parts: dict[str, Part]
    robot: RobotNames
    xml: str
    robot_base: tuple[float, float, float] = (ROBOT_X, 0.0, TABLE_TOP)
    part_ids: dict[str, int] = field(default_factory=dict)  # part name -> segmentation id (1-based)
    geom_part_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))


def _support_category(task: SceneSpec) -> str | None:
    """The category of the fixture that supports the others: the first table (or the floor)."""
    for fixture in task.fixtures:
        if "table" in fixture.category or fixture.category == "floor":
            return fixture.category
    return None


def build_scene(task: SceneSpec, look: Look = Look(), extra_objects: tuple[tuple[str, str], ...] = ()) -> Scene:
    """Compile the scene of ``task``; ``extra_objects`` are (name, category) distractors."""
    spec = mujoco.MjSpec()
    spec.modelname = task.name or "task"
    spec.option.timestep = PHYSICS_DT
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.noslip_iterations = 3
    spec.visual.global_.offwidth = 640
    spec.visual.global_.offheight = 640
    spec.worldbody.add_light(
        name="key", pos=[0.5, 0.0, 3.0], dir=[0, 0, -1], diffuse=[look.light_diffuse] * 3, castshadow=False
    )
    spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1], rgba=[0.35, 0.35, 0.38, 1]
    )
    support = _support_category(task)
    # The robot stands level with what it works on: on a pedestal at a table, on the ground where the floor is the
    # support (LIBERO's floor scenes), so its workspace box (z = 0 at the base) starts at that surface.
    on_floor = support == "floor"
    base = (ROBOT_X if task.robot_x is None else task.robot_x, 0.0, 0.0 if on_floor else TABLE_TOP)
    if not on_floor:
        pedestal_h = base[2] / 2
        spec.worldbody.add_geom(
            name="robot_pedestal",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.12, 0.12, pedestal_h],
            pos=[base[0], base[1], pedestal_h],
            rgba=[0.2, 0.2, 0.2, 1],
        )
    robot = RobotNames()
    add_panda(spec, base, robot)
    parts: dict[str, Part] = {}
    entities = [(e.name, e.category) for e in task.entities] + list(extra_objects)
    if support is None:  # tasks name their table; a spec without one still gets a surface
        entities.insert(0, ("main_table", "table"))
    for i, (name, category) in enumerate(entities):
        builder = catalog.builder_for(category)
        is_table = catalog.is_fixture(category) and ("table" in category or category == "floor")
        # Parked apart from each other, under the floor level for non-tables; resets place them.
        pos = (0.0, 0.0, 0.0) if is_table else (3.0 + 0.5 * i, 3.0, 0.0)
        rgba = look.table_rgba if is_table and look.table_rgba else None
        parts[name] = builder(spec, name, pos, 0.0, rgba)
    add_cameras(
        spec,
        robot.hand_body,
        np.array([0.0, 0.0, base[2]]),
        np.array(look.camera_jitter) if look.camera_jitter else None,
    )
    model = spec.compile()
    part_ids = {name: i + 1 for i, name in enumerate(parts)}
    return Scene(
        model=model,
        parts=parts,
        robot=robot,
        xml=spec.to_xml(),
        robot_base=base,
        part_ids=part_ids,
        geom_part_ids=_geom_part_ids(model, parts, part_ids),
    )


def _geom_part_ids(model: mujoco.MjModel, parts: dict[str, Part], part_ids: dict[str, int]) -> np.ndarray:
    """Segmentation id of each geom: the part whose root body is its body's ancestor."""
    root_of = {model.body(p.body).id: part_ids[name] for name, p in parts.items()}
    ids = np.zeros(model.ngeom, dtype=np.int32)
    for g in range(model.ngeom):
        body = model.geom_bodyid[g]
        while body != 0 and body not in root_of:
            body = model.body_parentid[body]
        ids[g] = root_of.get(body, 0)
    return ids
