"""The truth of LIBERO's predicates in a MuJoCo state.

``On(a, b)`` and ``In(a, b)`` hold when a's origin (the centre of its bottom) is inside b's
site box: top sites bracket a support surface (from 1 cm below to 3 cm above it), region
sites bound a volume (a drawer's inside). An *area* (a BDDL region with ranges) is a set
of xy boxes within its support's top site.

Each predicate argument is resolved once, when the environment is built, to what the
state must be read from: a part's root body (its origin is the centre of its bottom),
a region site (a box: object-defined regions such as a drawer's inside), an *area*
(boxes on a support's top, the ``(:ranges ...)`` of a BDDL region) or an articulation
joint with its thresholds. Evaluation is then a few array reads per predicate.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..world.geometry import TOP_BELOW
from ..world.parts import Articulation, Part
from .spec import Predicate, TaskSpec, TaskSpecError

IN_MARGIN = 0.01
UP_HEIGHT = 0.05  # m above where it started


@dataclass(frozen=True)
class Site:
    id: int


@dataclass(frozen=True)
class Area:
    """Boxes (x0, y0, x1, y1) on the top surface of a support, given by the support's top site."""

    support_site: int
    boxes: tuple[tuple[float, float, float, float], ...]


@dataclass(frozen=True)
class Joint:
    qpos: int
    articulation: Articulation


def _site(model: mujoco.MjModel, name: str) -> Site:
    return Site(model.site(name).id)


def resolve_place(
    model: mujoco.MjModel, task: TaskSpec, parts: dict[str, Part], name: str, contain: bool
) -> Site | Area:
    """A place predicates put things on or in: a region (site or area) or a part (its container or top)."""
    for region in task.regions:
        if region.name == name:
            target = parts.get(region.target)
            if target is None:
                raise TaskSpecError(f"region {name!r} targets {region.target!r}, which is not in task {task.name!r}")
            if region.ranges:
                return Area(model.site(target.top_site).id, region.ranges)
            site = target.regions.get(region.local_name)
            if site is None:
                raise TaskSpecError(
                    f"{region.target} ({target.category}) has no region {region.local_name!r}; "
                    f"it has: {', '.join(sorted(target.regions))}"
                )
            return _site(model, site)
    part = parts.get(name)
    if part is None:
        raise TaskSpecError(f"{name!r} is neither a region nor a part of task {task.name!r}")
    containers = [site for local, site in part.regions.items() if "contain" in local]
    return _site(model, containers[0] if contain and containers else part.top_site)


def resolve_articulation(model: mujoco.MjModel, task: TaskSpec, parts: dict[str, Part], name: str) -> Joint:
    for region in task.regions:
        if region.name == name and region.target in parts:
            art = parts[region.target].articulations.get(region.local_name)
            if art is None:
                raise TaskSpecError(
                    f"{region.target} cannot open or close {region.local_name!r}; articulated parts: "
                    f"{', '.join(parts[region.target].articulations) or 'none'}"
                )
            return Joint(model.joint(art.joint).qposadr[0], art)
    part = parts.get(name)
    if part is None or not part.articulations:
        raise TaskSpecError(f"{name!r} has nothing to open, close or turn in task {task.name!r}")
    art = next(iter(part.articulations.values()))
    return Joint(model.joint(art.joint).qposadr[0], art)


def drawer_of(model: mujoco.MjModel, parts: dict[str, Part], place: Site | Area) -> tuple[Part, Articulation] | None:
    """The cabinet and the drawer whose inside ``place`` is, or None when ``place`` is not in a drawer."""
    if isinstance(place, Area):
        return None
    name = model.site(place.id).name
    for part in parts.values():
        for local, site in part.regions.items():
            art = part.articulations.get(local)
            if site == name and art is not None and art.kind == "drawer":
                return part, art
    return None


def resting_point(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    parts: dict[str, Part],
    place: Site | Area,
    xy: tuple[float, float] = (0.0, 0.0),
    floor_lift: float = 0.0,
) -> np.ndarray:
    """World point where the bottom of something set down on or in ``place`` rests.

    On an area or a top site that is the support surface (``TOP_BELOW`` above the site box's
    floor); in a region site, the box's floor raised by ``floor_lift``. ``xy`` is in the
    site's frame (an area's box coordinates).
    """
    site = place.support_site if isinstance(place, Area) else place.id
    on_surface = isinstance(place, Area) or any(p.top_site == model.site(site).name for p in parts.values())
    z = -model.site_size[site][2] + (TOP_BELOW if on_surface else floor_lift)
    return data.site_xpos[site] + data.site_xmat[site].reshape(3, 3) @ np.array([xy[0], xy[1], z])


def _in_box(local: np.ndarray, half: np.ndarray, margin: float) -> bool:
    return bool(np.all(np.abs(local) <= half + margin))


def _local(data: mujoco.MjData, site: int, point: np.ndarray) -> np.ndarray:
    return data.site_xmat[site].reshape(3, 3).T @ (point - data.site_xpos[site])


class PredicateEvaluator:
    """Evaluates a list of predicates of ``task`` in MuJoCo states of ``model``."""

    def __init__(
        self, model: mujoco.MjModel, task: TaskSpec, parts: dict[str, Part], predicates: tuple[Predicate, ...]
    ):
        self.model = model
        self.predicates = predicates
        self._checks = [self._compile(task, parts, p) for p in predicates]
        self._start_z: dict[int, float] = {}

    def _body(self, parts: dict[str, Part], name: str) -> int:
        if name not in parts:
            raise TaskSpecError(f"{name!r} is not an object or fixture of this task; known: {', '.join(parts)}")
        return self.model.body(parts[name].body).id

    def _compile(self, task: TaskSpec, parts: dict[str, Part], p: Predicate):
        m = self.model
        if p.name in ("On", "In"):
            body = self._body(parts, p.args[0])
            place = resolve_place(m, task, parts, p.args[1], contain=p.name == "In")
            return (p.name, body, place)
        if p.name == "Up":
            return ("Up", self._body(parts, p.args[0]), None)
        return (p.name, None, resolve_articulation(m, task, parts, p.args[0]))

    def remember_start(self, data: mujoco.MjData) -> None:
        """Heights at reset, for Up."""
        self._start_z = {body: float(data.xpos[body][2]) for kind, body, _ in self._checks if kind == "Up"}

    def values(self, data: mujoco.MjData) -> list[bool]:
        return [self._value(data, check) for check in self._checks]

    def _value(self, data: mujoco.MjData, check) -> bool:
        kind, body, target = check
        if kind == "Up":
            return float(data.xpos[body][2]) >= self._start_z.get(body, np.inf) + UP_HEIGHT
        if kind in ("On", "In"):
            return self._placed(data, kind, body, target)
        q = float(data.qpos[target.qpos])
        art = target.articulation
        return q >= art.open_at if kind in ("Open", "TurnOn") else q <= art.closed_at

    def _placed(self, data: mujoco.MjData, kind: str, body: int, place: Site | Area) -> bool:
        point = data.xpos[body]
        if isinstance(place, Area):
            local = _local(data, place.support_site, point)
            if abs(local[2]) > self.model.site_size[place.support_site][2]:
                return False
            return any(x0 <= local[0] <= x1 and y0 <= local[1] <= y1 for x0, y0, x1, y1 in place.boxes)
        margin = IN_MARGIN if kind == "In" else 0.0
        return _in_box(_local(data, place.id, point), self.model.site_size[place.id], margin)
