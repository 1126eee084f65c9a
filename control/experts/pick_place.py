"""Pick-and-place: grasp an object from above at its grasp hint, carry it, set it down on or in a place.

Every transfer goes up, across and down: the hand (empty or carrying) first rises to a
height at which it passes over every part near its straight path (tall cartons in a
grocery grid, a basket's wall, a cabinet), then travels level, then descends onto the
grasp or the drop point. Where the object hangs from the TCP is measured after the
grasp, so objects held off-centre (a bowl by its rim, a pot by its handle) land centred.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Collection, Iterator

import numpy as np

from ...schemas.command import Command
from .. import panda
from ..tasks.predicates import Area, Site, drawer_of, resting_point
from ..world.parts import Articulation, Part
from .context import (
    FINGERS_BELOW_TCP,
    HAND_RADIUS,
    PRESHAPE_MARGIN,
    SkillContext,
    SkillFailed,
    preshape,
    raised,
    yaw_of,
)
from .motion import steps_for, yaw_matrix

APPROACH = 0.12  # m above a grasp or place point
PLACE_CLEARANCE = 0.015  # m between an object's bottom and the surface when it is let go
TRAVEL_SPEEDUP = 1.0  # level travel at the style's speed: faster carries shook cubes loose and onto plate rims
PICK_LIFT = 0.08  # m the hand rises after closing, to check the object came along (travel then rises further)
# m per commanded step while lifting: a heavy load held far from the wrist (a pot with food, by its handle) makes
# the servoed TCP sag about 2 cm below its target, and a step no longer than that barely lifts it.
LIFT_SPEED = 0.045
SLOW_ZONE = 0.04  # m above a grasp or drop point where the descent slows down
SLOW_SPEED = 0.015  # m per commanded step in that last stretch
MAX_STEP = 0.05  # m per policy step, the safety filter's translation limit
RELEASE_STEPS = 6  # policy steps over which the fingers let go of a placed object
PRESHAPE_CLEAR = 0.025  # m: preshape only where the part rises less than this above the grasp point
DRAWER_MARGIN = 0.006  # m between an object set in a drawer and the cabinet's front
FINGER_ROOM = 0.014  # m for the outer finger between an object and a drawer's front panel
FINGER_PAD_HALF = 0.012  # m: half a finger's width along the axis it closes on
FINGER_WIDTH_HALF = 0.011  # m: half a finger's width across that axis
FINGER_THICKNESS = 0.02  # m: a finger's thickness along the axis it closes on, pad included
OVERHEAD_MARGIN = 0.01  # m: how far the fingers may come down off where they were aimed (the servos lag)
#: The hand's body (m): half its length along the fingers' axis, half its thickness across, and how far above the
#: TCP it begins.
HAND_HALF_LENGTH, HAND_HALF_THICKNESS, HAND_ABOVE_TCP = 0.105, 0.032, 0.03
FINGER_CLEARANCE = 0.015  # m an open fingertip keeps from a neighbour's footprint, or the grasp is turned
PLACE_SPREAD = 0.7  # of a region's half extent: how far off its centre a place point may go (the drop jitters)
REACH = 0.78  # m from the robot's base, horizontally, that a grasp pointing down at table height is in reach


def _unit(vector: np.ndarray) -> np.ndarray:
    return vector / max(float(np.linalg.norm(vector)), 1e-9)


class PickPlace:
    def __init__(self, ctx: SkillContext) -> None:
        self.ctx = ctx

    def pick(self, part: Part, toward: np.ndarray | None = None) -> Iterator[Command]:
        """Grasp ``part`` and lift it. ``toward`` (world, horizontal): for a part whose grasp may be turned about
        its axis (a bowl's rim), take it on the side facing that way."""
        part, grasp_world, rot = self._grasp_frame(part, toward)
        body = self.ctx.body_id(part)
        origin = self.ctx.d.xpos[body].copy()
        gy = part.extra.get("grasp_yaw", 0.0) + float(self.ctx.rng.uniform(-0.12, 0.12))
        gy = self._finger_yaw(part, grasp_world, rot, gy)
        finger_axis = rot @ np.array([-np.sin(gy), np.cos(gy), 0.0])
        yaw = self.ctx.gripper_yaw_for_finger_axis(finger_axis)
        along = rot @ np.array([np.cos(gy), np.sin(gy), 0.0])  # across the fingers: a small offset is harmless
        grasp = self.ctx.world_to_base(grasp_world) + along * float(self.ctx.rng.uniform(-0.006, 0.006))
        grasp[2] += float(self.ctx.rng.uniform(-0.004, 0.002))
        above = part.height - float(grasp_world[2] - origin[2])
        # Fingers preshaped around a section with nothing above it (a rim, a handle); a bottle's neck
        # has its cap above, which the fingers must pass wide open.
        opening = preshape(part.extra.get("grasp_width", 2 * panda.FINGER_OPEN)) if above < PRESHAPE_CLEAR else -1.0
        yield from self.ctx.mover.grip(opening, 2)
        tcp = self.ctx.env.tcp_pose()[:3, 3]
        height = self.ctx.pass_over(tcp[:2], grasp[:2], FINGERS_BELOW_TCP, HAND_RADIUS, exclude=())
        yield from self._travel(grasp, max(height, grasp[2] + APPROACH), yaw)
        yield from self._descend(grasp, yaw)
        # The grasp point, not the origin, is checked: a pot held by its handle may tilt a little as it comes up.
        grasped = self.ctx.d.xmat[body].reshape(3, 3).T @ (grasp_world - self.ctx.d.xpos[body])
        start_z = float(grasp_world[2])
        yield from self.ctx.mover.grip(1.0)
        yield from self._vertical(raised(grasp, PICK_LIFT), yaw, speed=LIFT_SPEED, tolerance=0.015)
        lifted_z = float((self.ctx.d.xpos[body] + self.ctx.d.xmat[body].reshape(3, 3) @ grasped)[2])
        if lifted_z - start_z < PICK_LIFT / 2:
            raise SkillFailed(f"{part.name} was not lifted")

    def _grasp_frame(self, part: Part, toward: np.ndarray | None) -> tuple[Part, np.ndarray, np.ndarray]:
        """``part`` as the pick takes it (``_reachable_grasp``), its grasp point (world), and its frame turned to
        the side of its rim the grasp is taken on (``_rim_turn``)."""
        part = self._reachable_grasp(part)
        body = self.ctx.body_id(part)
        origin = self.ctx.d.xpos[body].copy()
        offset = self.ctx.site_pos(part.grasp_sites["grasp"]) - origin
        turn = self._rim_turn(part, origin, offset, toward)
        return part, origin + yaw_matrix(turn) @ offset, yaw_matrix(turn) @ self.ctx.d.xmat[body].reshape(3, 3)

    def _reachable_grasp(self, part: Part) -> Part:
        """``part`` as the pick takes it: a pan whose handle points away across the table, out of reach, is taken
        by its rim (its ``rim`` grasp and ``rim_*`` hints in place of the handle's)."""
        if "rim" not in part.grasp_sites:
            return part
        handle = self.ctx.site_pos(part.grasp_sites["grasp"])
        if float(np.linalg.norm(handle[:2] - self.ctx.base[:2])) <= REACH:
            return part
        rim = {key.removeprefix("rim_"): value for key, value in part.extra.items() if key.startswith("rim_")}
        return dataclasses.replace(part, grasp_sites={"grasp": part.grasp_sites["rim"]}, extra={**part.extra, **rim})

    def _finger_yaw(self, part: Part, grasp: np.ndarray, rot: np.ndarray, yaw: float) -> float:
        """The grasp yaw (part frame), among those the part's ``finger_symmetry`` makes equivalent, whose open
        fingers land clear of the neighbours: the hinted one unless its fingertips would come down on another
        part (a bowl's rim a few centimetres from a cube)."""
        step = part.extra.get("finger_symmetry", 0.0)
        if not step:
            return yaw
        reach = panda.FINGER_OPEN + FINGER_PAD_HALF
        choices = [yaw + k * step for k in range(round(np.pi / step))]

        def axis(option: float) -> np.ndarray:
            return rot @ np.array([-np.sin(option), np.cos(option), 0.0])

        def clearance(option: float) -> float:
            return self.ctx.axis_clearance(grasp, axis(option), reach, (part,))

        if clearance(yaw) >= FINGER_CLEARANCE and self._hand_fits(part, grasp, axis(yaw)):
            return yaw
        # the hand is 21 cm long along the fingers' axis: turned so, it comes down on a tall can beside a carton
        fitting = [option for option in choices if self._hand_fits(part, grasp, axis(option))]
        return max(fitting or choices, key=clearance)

    def _hand_fits(self, part: Part, grasp: np.ndarray, axis: np.ndarray) -> bool:
        """Whether nothing but ``part`` is over where the hand comes down to ``grasp`` (world) with its fingers
        closing along ``axis``: the open fingers either side, and the hand's body above them, 21 cm long that way
        (a drawer pulled out beside a bowl, a tall can beside a carton)."""
        return not self._under_hand(part, grasp, axis)

    def _under_hand(self, part: Part, grasp: np.ndarray, axis: np.ndarray) -> list[int]:
        """The root bodies but ``part``'s that the hand coming down to ``grasp`` would meet (``_hand_fits``)."""
        opening = min(panda.FINGER_OPEN, part.extra.get("grasp_width", 2 * panda.FINGER_OPEN) / 2 + PRESHAPE_MARGIN)
        fingers = (opening + FINGER_THICKNESS + OVERHEAD_MARGIN, FINGER_WIDTH_HALF + OVERHEAD_MARGIN, 0.0)
        hand = (HAND_HALF_LENGTH + OVERHEAD_MARGIN, HAND_HALF_THICKNESS + OVERHEAD_MARGIN, HAND_ABOVE_TCP)
        along = _unit(np.array([axis[0], axis[1], 0.0]))
        side = np.array([-along[1], along[0], 0.0])
        hits = (
            self.ctx.above(grasp + k * length * along + j * width * side + [0.0, 0.0, up])
            for length, width, up in (fingers, hand)
            for k in np.linspace(-1.0, 1.0, 5)
            for j in np.linspace(-1.0, 1.0, 3)
        )
        return [hit for hit in hits if hit not in (-1, self.ctx.body_id(part))]

    def blocker(self, part: Part, toward: np.ndarray | None, keep: Collection[str]) -> Part | None:
        """What stands where the hand must come down to grasp ``part`` however it turns (a tall can beside a
        carton that only one pair of faces fits the fingers), when that is something the hand can pick and set
        aside and not one of the parts named in ``keep`` (those the task is about); else None."""
        part, grasp, rot = self._grasp_frame(part, toward)
        gy = self._finger_yaw(part, grasp, rot, part.extra.get("grasp_yaw", 0.0))
        hits = self._under_hand(part, grasp, rot @ np.array([-np.sin(gy), np.cos(gy), 0.0]))
        parts = self.ctx.env.scene.parts.values()
        movable = {self.ctx.body_id(p): p for p in parts if p.movable and p is not part and p.name not in keep}
        found = Counter(movable[hit].name for hit in hits if hit in movable)
        if not found or found.total() != len(hits):  # nothing in the way, or a fixture that cannot be moved
            return None
        most = self.ctx.env.scene.parts[found.most_common(1)[0][0]]
        return most if "grasp" in most.grasp_sites else None

    def _rim_turn(self, part: Part, origin: np.ndarray, offset: np.ndarray, toward: np.ndarray | None) -> float:
        """The turn (a multiple of the part's grasp symmetry, 0 for parts without one) of the grasp point ``offset``
        around the part at ``origin``. Of the points the arm reaches (``REACH`` from its base: a far rim at a
        table's far side is beyond it) with nothing over them or over the open fingers (a drawer pulled out above):
        the one facing ``toward``, or else the one with the most room to the parts around (not against a
        cabinet's handles)."""
        step = part.extra.get("grasp_symmetry", 0.0)
        if not step:
            return 0.0
        points = {k * step: origin + yaw_matrix(k * step) @ offset for k in range(round(2 * np.pi / step))}
        reach = {turn: float(np.linalg.norm(point[:2] - self.ctx.base[:2])) for turn, point in points.items()}
        reached = [turn for turn in points if reach[turn] <= REACH] or [min(reach, key=reach.__getitem__)]

        def open_above(turn: float) -> bool:  # fingers close across the rim: along the radius
            return self._hand_fits(part, points[turn], points[turn] - origin)

        if toward is None and 0.0 in reached and open_above(0.0) and self.ctx.point_clearance(points[0.0], (part,)) > 0:
            return 0.0  # where the hint puts it, unless something is over it, in its way or out of reach
        free = [turn for turn in reached if open_above(turn)] or reached
        if toward is not None:  # the hand's length (along the fingers' axis, across the rim) along the drawer's front
            return min(free, key=lambda turn: abs(float(_unit((points[turn] - origin)[:2]) @ toward[:2])))
        return max(free, key=lambda turn: self.ctx.point_clearance(points[turn], (part,)))

    def place(self, part: Part, place: Site | Area, *, shared: bool = False) -> Iterator[Command]:
        """Set ``part`` down on or in ``place``; ``shared``: something else goes there later, so leave it room."""
        drawer = drawer_of(self.ctx.m, self.ctx.env.scene.parts, place)
        target = self._drawer_point(place, *drawer, part) if drawer else self._place_point(place, part, shared)
        tcp = self.ctx.env.tcp_pose()
        yaw = yaw_of(tcp[:3, :3] @ self.ctx.mover.down.T)
        # Where the object hangs from the TCP now, measured rather than assumed from the grasp hint: objects
        # grasped off-centre or that slipped in the fingers would otherwise land that far from the target.
        # The yaw is held while placing, so the offset stays.
        origin = self.ctx.world_to_base(self.ctx.d.xpos[self.ctx.body_id(part)])
        held = tcp[:3, 3] - origin
        drop = self.ctx.world_to_base(target) + held + np.array([0.0, 0.0, PLACE_CLEARANCE])
        jitter = self.ctx.rng.uniform(-0.008, 0.008, 2)
        if drawer:  # an open drawer leaves about a centimetre each way along its slide: jitter across it only
            out = self.ctx.drawer_out(drawer[1])[:2]
            jitter -= (jitter @ out) * out
        drop[:2] += jitter
        target_xy = drop[:2] - held[:2]
        height = self.ctx.pass_over(origin[:2], target_xy, held[2], part.footprint, exclude=(part.name,))
        yield from self._travel(drop, max(height, drop[2] + APPROACH * 0.8), yaw)
        yield from self._descend(drop, yaw)
        # Opened only a little wider than what they held: opened fully, the fingers reached out into a plate's
        # rim a few centimetres away, tipped the plate and flicked the cube off it.
        yield from self.ctx.mover.release(RELEASE_STEPS, preshape(part.extra.get("grasp_width", 0.0)))
        yield from self._vertical(raised(drop, 0.1), yaw, speed=0.02, tolerance=0.02)

    def _travel(self, goal: np.ndarray, height: float, yaw: float) -> Iterator[Command]:
        """Rise to ``height`` (base frame), travel level to above ``goal``, and stop there (the caller descends)."""
        mover = self.ctx.mover
        speed = min(mover.style.speed * TRAVEL_SPEEDUP, MAX_STEP)
        tcp = self.ctx.env.tcp_pose()[:3, 3]
        if tcp[2] < height - 0.01:
            # Twice the usual budget: far out and loaded, the arm rises slower than elsewhere, and travelling on
            # before it is up would drag what it carries across whatever it was meant to pass over.
            rise = np.array([tcp[0], tcp[1], height])
            budget = 2 * steps_for(height - tcp[2], mover.style.speed)
            yield from mover.to(rise, yaw, speed=mover.style.speed, tolerance=0.01, max_steps=budget)
        above = np.array([goal[0], goal[1], height])
        distance = float(np.linalg.norm(above - self.ctx.env.tcp_pose()[:3, 3]))
        yield from mover.to(above, yaw, tolerance=0.01, speed=speed, max_steps=steps_for(distance, speed))

    def _descend(self, goal: np.ndarray, yaw: float) -> Iterator[Command]:
        """Down onto a grasp or drop point: at the style's speed, then gently for the last few centimetres."""
        yield from self._vertical(raised(goal, SLOW_ZONE), yaw, speed=self.ctx.mover.style.speed, tolerance=0.01)
        yield from self._vertical(goal, yaw, speed=SLOW_SPEED)

    def _vertical(
        self, goal: np.ndarray, yaw: float, *, speed: float, tolerance: float | None = None
    ) -> Iterator[Command]:
        """A slow straight move (a descent onto a grasp or drop point, a lift) with a budget for its length."""
        distance = float(np.linalg.norm(goal - self.ctx.env.tcp_pose()[:3, 3]))
        yield from self.ctx.mover.to(goal, yaw, speed=speed, tolerance=tolerance, max_steps=steps_for(distance, speed))

    def _drawer_point(self, place: Site, cabinet: Part, art: Articulation, part: Part) -> np.ndarray:
        """Where ``part``'s bottom goes in an open drawer: 1 cm above the floor of its pulled-out stretch, clear of
        the cabinet it slides under (reached from above, nothing may overhang it) and, on the outer side, with
        room for the fingers holding the part there."""
        ctx = self.ctx
        out = ctx.drawer_out(art)

        def reach(site: int) -> tuple[float, float]:
            """The site's centre and its half extent, along ``out``."""
            half = np.abs(ctx.d.site_xmat[site].reshape(3, 3).T @ out) @ ctx.m.site_size[site]
            return float(ctx.d.site_xpos[site] @ out), float(half)

        centre, half = reach(place.id)
        carcass, carcass_half = reach(ctx.m.site(cabinet.top_site).id)
        low = carcass + carcass_half + part.footprint + DRAWER_MARGIN
        high = centre + half - part.footprint - FINGER_ROOM
        along = (low + high) / 2 if low <= high else high
        local = ctx.d.site_xmat[place.id].reshape(3, 3).T @ (out * (along - centre))
        return resting_point(ctx.m, ctx.d, ctx.env.scene.parts, place, (local[0], local[1]), floor_lift=0.01)

    def _place_point(self, place: Site | Area, part: Part, shared: bool) -> np.ndarray:
        """World point where ``part``'s bottom should come to rest (1 cm above a region's floor): a region's centre;
        where something else goes later (the first of two moka pots on one burner), its corner nearest the robot;
        where something stands already, the point of the region farthest from what stands there."""
        ctx = self.ctx
        if isinstance(place, Area):
            x0, y0, x1, y1 = place.boxes[0]
            return resting_point(ctx.m, ctx.d, ctx.env.scene.parts, place, ((x0 + x1) / 2, (y0 + y1) / 2))
        owner = ctx.m.body_rootid[ctx.m.site_bodyid[place.id]]  # a plate's own region: the plate is no obstacle
        others = [
            ctx.d.xpos[ctx.body_id(other)][:2]
            for other in ctx.env.scene.parts.values()
            if other.movable and other is not part and ctx.body_id(other) != owner
        ]

        def point(xy: tuple[float, float]) -> np.ndarray:
            return resting_point(ctx.m, ctx.d, ctx.env.scene.parts, place, xy, floor_lift=0.01)

        def room(xy: tuple[float, float]) -> float:
            return min((float(np.linalg.norm(point(xy)[:2] - o)) for o in others), default=np.inf)

        hx, hy = ctx.m.site_size[place.id][:2] * PLACE_SPREAD
        if shared:
            corners = [(x, y) for x in (-hx, hx) for y in (-hy, hy)]
            return point(min(corners, key=lambda xy: float(np.linalg.norm(point(xy)[:2] - ctx.base[:2]))))
        if room((0.0, 0.0)) >= part.footprint:
            return point((0.0, 0.0))
        return point(max(((x, y) for x in (-hx, 0.0, hx) for y in (-hy, 0.0, hy)), key=room))
