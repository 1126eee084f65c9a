"""Sampling a task's initial layout from its init predicates, with overlap rejection.

Fixtures are placed first (they are mocap bodies), the state is propagated so their
sites are where they will be, then objects are placed on areas (uniform in the region's
boxes and yaw ranges), on other objects (stacked, bottom first), or inside region sites.

Overlaps are rejected as LIBERO's samplers (robosuite's) reject them, no stricter. Parts meet
when their bases do on the same surface (the site they stand on or in: a drawer is not the
cabinet's top), touching counted as in robosuite's ``dist <= r1 + r2``, with no margin. A round
part's base is its disc; a box-shaped one's is its ``outline`` (boxes meet by separating axes),
since the disc around a cabinet or a cookie box reaches where the box is not, and LIBERO's scenes
put neighbours there. Fixtures themselves are placed unchecked, as LIBERO places them
(``ensure_valid_placement=False``): the file lays them out. A layout that cannot be completed is
retried from scratch, and after that a clear error says which part found no room where.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..world.parts import Part, outline_distance
from .predicates import Area, Site, resolve_articulation, resolve_place, resting_point
from .spec import Predicate, TaskSpec, TaskSpecError

TRIES_PER_PART = 200
LAYOUT_TRIES = 50
PLACEMENT_SPREAD = 0.08  # m: how far outside its demo region the "placement" variant samples


#: How far past its ``open_at`` an articulation an init predicate opens is set (m, or rad).
INIT_OPEN_PAST = 0.005


class LayoutError(TaskSpecError):
    """No layout satisfies the init predicates."""


@dataclass(frozen=True)
class Placement:
    part: str
    pos: np.ndarray  # bottom centre, world
    yaw: float
    #: The site of the surface it stands on or in: overlaps are checked per surface, so a bowl in a cabinet's drawer
    #: and one on its top do not meet (LIBERO's sampler tells them apart by height).
    support: str


def yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def _site_frame(data: mujoco.MjData, site: int) -> tuple[np.ndarray, np.ndarray]:
    return data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy()


def _site_yaw(rot: np.ndarray) -> float:
    return float(np.arctan2(rot[1, 0], rot[0, 0]))


class LayoutSampler:
    def __init__(self, model: mujoco.MjModel, task: TaskSpec, parts: dict[str, Part], *, widen: bool = False) -> None:
        self.model = model
        self.task = task
        self.parts = parts
        self.widen = widen
        self.place_preds = [p for p in task.init if p.name in ("On", "In")]
        self.joint_preds = [p for p in task.init if p.name in ("Open", "Close", "TurnOn", "TurnOff")]
        for p in self.place_preds:
            if p.args[0] not in parts:
                raise TaskSpecError(f"init {p} places {p.args[0]!r}, which is not a fixture or object of the task")
        self._places = {
            str(p): resolve_place(model, task, parts, p.args[1], contain=p.name == "In") for p in self.place_preds
        }
        self._joints = {str(p): resolve_articulation(model, task, parts, p.args[0]) for p in self.joint_preds}

    def apply(self, data: mujoco.MjData, rng: np.random.Generator) -> list[Placement]:
        """Place everything in ``data`` (fixtures, objects, articulations); returns the placements."""
        last_error = ""
        for _ in range(LAYOUT_TRIES):
            try:
                return self._try(data, rng)
            except _NoRoom as exc:
                last_error = str(exc)
        raise LayoutError(
            f"task {self.task.name!r}: no valid initial layout after {LAYOUT_TRIES} tries; "
            f"last failure: {last_error}. Widen the region's ranges or remove objects."
        )

    def _try(self, data: mujoco.MjData, rng: np.random.Generator) -> list[Placement]:
        mujoco.mj_forward(self.model, data)  # supports' sites must be where the supports are
        placed: list[Placement] = []
        fixtures = [p for p in self.place_preds if not self.parts[p.args[0]].movable]
        objects = [p for p in self.place_preds if self.parts[p.args[0]].movable]
        for pred in fixtures:
            placed.append(self._place(data, pred, placed, rng))
            self._set_pose(data, placed[-1])
        # Drawers and doors before the objects: something put In an open drawer goes where the drawer is open to.
        for pred in self.joint_preds:
            joint = self._joints[str(pred)]
            art = joint.articulation
            opening = pred.name in ("Open", "TurnOn")
            end = float(self.model.jnt_range[self.model.joint(art.joint).id][1])
            # Open just past where it counts as open (LIBERO's cabinets: 14 of 16 cm), no further into the room
            data.qpos[joint.qpos] = min(art.open_at + INIT_OPEN_PAST, end) if opening else min(0.0, art.closed_at)
        mujoco.mj_forward(self.model, data)
        for pred in self._stack_order(objects):
            placed.append(self._place(data, pred, placed, rng))
            self._set_pose(data, placed[-1])
            mujoco.mj_forward(self.model, data)
        return placed

    def _stack_order(self, preds: list[Predicate]) -> list[Predicate]:
        """Objects standing on other objects come after what they stand on."""
        order: list[Predicate] = []
        pending = list(preds)
        while pending:
            ready = [p for p in pending if p.args[1] not in {q.args[0] for q in pending}]
            if not ready:
                raise TaskSpecError(f"init predicates stack objects in a cycle: {', '.join(map(str, pending))}")
            order += ready
            pending = [p for p in pending if p not in ready]
        return order

    def _place(self, data: mujoco.MjData, pred: Predicate, placed: list[Placement], rng) -> Placement:
        name, where = pred.args
        part = self.parts[name]
        place = self._places[str(pred)]
        for _ in range(TRIES_PER_PART):
            candidate = self._candidate(data, name, where, place, rng)
            if not self._overlaps(candidate, part, placed):
                return candidate
        raise _NoRoom(f"{name} found no free spot in {where}")

    def _candidate(self, data, name: str, where: str, place: Site | Area, rng) -> Placement:
        if isinstance(place, Area):
            _origin, rot = _site_frame(data, place.support_site)
            x0, y0, x1, y1 = place.boxes[rng.integers(len(place.boxes))]
            local = self._sample_box(rng, x0, y0, x1, y1)
            pos = resting_point(self.model, data, self.parts, place, (local[0], local[1]))
            region = next(r for r in self.task.regions if r.name == where)
            yaw_lo, yaw_hi = region.yaw_ranges[rng.integers(len(region.yaw_ranges))] if region.yaw_ranges else (0, 0)
            yaw = _site_yaw(rot) + float(rng.uniform(yaw_lo, yaw_hi))
            return Placement(name, pos, yaw, self.model.site(place.support_site).name)
        _origin, rot = _site_frame(data, place.id)
        pos = resting_point(self.model, data, self.parts, place)
        return Placement(name, pos, _site_yaw(rot), self.model.site(place.id).name)

    def _sample_box(self, rng, x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
        if not self.widen:
            return np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
        s = PLACEMENT_SPREAD
        while True:  # outside the demo box, within the spread around it
            point = np.array([rng.uniform(x0 - s, x1 + s), rng.uniform(y0 - s, y1 + s)])
            if not (x0 <= point[0] <= x1 and y0 <= point[1] <= y1):
                return point

    def _overlaps(self, candidate: Placement, part: Part, placed: list[Placement]) -> bool:
        if not part.movable:
            return False  # fixtures: where the file puts them
        return any(  # only parts sharing a surface can collide at layout
            other.support == candidate.support and _bases_meet(candidate, part, other, self.parts[other.part])
            for other in placed
        )

    def _set_pose(self, data: mujoco.MjData, placement: Placement) -> None:
        part = self.parts[placement.part]
        body = self.model.body(part.body)
        quat = yaw_quat(placement.yaw)
        if part.movable:
            joint = self.model.joint(f"{part.name}_joint")
            adr, dof = joint.qposadr[0], joint.dofadr[0]
            data.qpos[adr : adr + 3] = placement.pos + np.array([0, 0, 0.002])  # drop from 2 mm, not from inside
            data.qpos[adr + 3 : adr + 7] = quat
            data.qvel[dof : dof + 6] = 0.0
        else:
            mocap = body.mocapid[0]
            if mocap < 0:
                raise TaskSpecError(f"fixture {part.name} is not a mocap body; it cannot be placed at reset")
            data.mocap_pos[mocap] = placement.pos
            data.mocap_quat[mocap] = quat


def _bases_meet(a: Placement, part_a: Part, b: Placement, part_b: Part) -> bool:
    """Whether two bases touch: a round base is its disc, a box-shaped one its outline (touching counts, as in
    robosuite's ``<=``). Discs that miss each other are the quick answer, since a disc holds its part's outline."""
    offset = a.pos[:2] - b.pos[:2]
    if np.linalg.norm(offset) > part_a.footprint + part_b.footprint:
        return False
    if part_a.outline is None and part_b.outline is None:
        return True
    if part_a.outline is None:
        return outline_distance(offset, b.yaw, part_b.outline) <= part_a.footprint
    if part_b.outline is None:
        return outline_distance(-offset, a.yaw, part_a.outline) <= part_b.footprint
    return _rectangles_meet(_corners(a, part_a.outline), _corners(b, part_b.outline))


def _corners(placement: Placement, outline: tuple[float, float, float, float]) -> np.ndarray:
    x0, y0, x1, y1 = outline
    c, s = np.cos(placement.yaw), np.sin(placement.yaw)
    local = np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
    return local @ np.array([[c, s], [-s, c]]) + placement.pos[:2]


def _rectangles_meet(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating axes: two rectangles (corners in order) are apart iff their projections part on some edge normal."""
    for corners in (a, b):
        for edge in (corners[1] - corners[0], corners[3] - corners[0]):
            axis = np.array([-edge[1], edge[0]])
            pa, pb = a @ axis, b @ axis
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


class _NoRoom(Exception):
    pass
