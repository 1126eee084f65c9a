"""Fixtures: tables, the floor, and furniture and appliances with drawers, doors and knobs.

A fixture's root body is a mocap body (no free joint), so a reset can move it and
``mj_getState`` records where it is; its moving parts are child bodies with one joint
each, named ``<name>_<part>_joint``, with damping and friction loss so they stay where
the robot leaves them (and closed at reset, where the joint value is 0).

Conventions:

* **Front is local +x.** Drawers slide out along the fixture's +x axis, the microwave
  door and the stove's knob face +x, shelves and racks are open at +x. The robot sits
  at world -x facing +x, so a fixture meant to face it is placed with ``yaw = pi``
  (LIBERO's cabinet at y = -0.3 with yaw pi opens its drawers toward the robot).
* Drawer joints measure how far the drawer is out (m, range 0..0.18); ``Open`` holds
  from 0.08, ``Close`` up to 0.01. The door and knob joints measure the opening angle
  (rad): the door opens outward from 0 (``Open`` from 1.0 rad); the knob turns from 0
  (``TurnOn`` from 0.5 rad, ``TurnOff`` up to 0.1).
* Articulations are keyed by the region they open (``top_region`` -> the top drawer)
  or by their part (``door``, ``knob``); each has a ``handle_site`` at the centre of
  the bar (or lever) a gripper grasps or pushes, also listed in ``grasp_sites``.
  ``extra["<key>_handle_width"]`` is the bar's thickness (1.4 cm).
* Drawer handles are 10 cm bars along y standing 5 cm off the drawer front. Grasp
  them **from the front**: the hand pointing into the cabinet (along the fixture's
  -x), fingers closing vertically across the bar, then pull along +x. A top-down
  grasp does not fit: the Panda hand is 20 cm long along its closing direction, so
  with the fingers straddling the bar (closing along x) it would hit the carcass.
  The microwave's door handle is a vertical bar on the door's free edge, graspable
  from the front or from above with the fingers closing along the door (fixture y);
  pull it along the door's arc. The stove's knob is turned by pushing its lever's
  tip sideways (toward the fixture's +y) with closed fingers.
* Tables are the support surface: their ``top_site`` is the table top and
  ``Part.height`` is the table height (0.80 m, so a table at the origin has its top at
  z = 0.80). Every fixture also has a ``top_side`` region where LIBERO names one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

from roboreel.control.world.geometry import (
    DARK,
    LIGHT_WOOD,
    METAL,
    RGBA,
    WHITE,
    WOOD,
    Container,
    Shelving,
    Vec3,
    add_container,
    add_divider,
    add_root,
    add_shelving,
    box,
    capsule,
    colour_or,
    compartment_site,
    cylinder,
    distribute_mass,
    point_site,
    region_site,
    top_site,
    yaw_quat,
)
from roboreel.control.world.parts import Articulation, Part

FLOOR = (0.45, 0.42, 0.38, 1.0)

TABLE_HEIGHT = 0.80
#: Drawer slide: how far a drawer can come out, and the thresholds for Open / Close.
DRAWER_TRAVEL = 0.18
DRAWER_OPEN_AT = 0.08
DRAWER_CLOSED_AT = 0.01
#: Handle bars: radius, how far they stand off the surface they are on, half their length.
BAR_RADIUS = 0.007
BAR_STANDOFF = 0.05
BAR_HALF = 0.05
KNOB_HEIGHT = 0.02
_SLIDE = mujoco.mjtJoint.mjJNT_SLIDE
_HINGE = mujoco.mjtJoint.mjJNT_HINGE


def _fixture(
    name: str,
    category: str,
    outline: tuple[float, float, float, float],
    height: float,
    top: str,
    regions: dict[str, str] | None = None,
    articulations: dict[str, Articulation] | None = None,
    extra: dict[str, float] | None = None,
) -> Part:
    """Describe a fixture; ``regions`` always includes ``top``; ``outline`` is its base (x0, y0, x1, y1)."""
    articulations = articulations or {}
    x0, y0, x1, y1 = outline
    return Part(
        name=name,
        category=category,
        body=name,
        movable=False,
        footprint=max(math.hypot(x, y) for x in (x0, x1) for y in (y0, y1)),
        height=height,
        top_site=top,
        regions={"top": top, **(regions or {})},
        articulations=articulations,
        grasp_sites={key: a.handle_site for key, a in articulations.items() if a.handle_site},
        extra=extra or {},
        outline=outline,
    )


def turned_outline(outline: tuple[float, float, float, float], yaw: float) -> tuple[float, float, float, float]:
    """An outline (x0, y0, x1, y1) of geometry built turned by ``yaw`` (a multiple of pi/2) about the part's origin."""
    quarter = round(yaw / (math.pi / 2)) % 4
    x0, y0, x1, y1 = outline
    for _ in range(quarter):  # a quarter turn: (x, y) -> (-y, x)
        x0, y0, x1, y1 = -y1, x0, -y0, x1
    return (x0, y0, x1, y1)


def _centred(hx: float, hy: float) -> tuple[float, float, float, float]:
    return (-hx, -hy, hx, hy)


def _top_and_side(body: mujoco.MjsBody, name: str, half_xy: tuple[float, float], z: float) -> tuple[str, dict]:
    """The ``top`` site and an identical ``top_side`` region (LIBERO's name for a fixture's top surface)."""
    top = top_site(body, f"{name}_top", half_xy, z)
    return top, {"top_side": top_site(body, f"{name}_top_side", half_xy, z)}


def add_bar(
    body: mujoco.MjsBody,
    site_name: str,
    centre: Vec3,
    along: str,
    standoff_axis: str,
    rgba: RGBA,
    standoff: float = BAR_STANDOFF,
) -> list[mujoco.MjsGeom]:
    """A handle bar along ``along`` centred at ``centre``, on two posts reaching back ``standoff`` along
    -``standoff_axis`` to the surface it is mounted on; a site named ``site_name`` marks the bar's centre."""
    geoms = [capsule(body, BAR_RADIUS, BAR_HALF, centre, along, rgba)]
    a, s = "xyz".index(along), "xyz".index(standoff_axis)
    for sign in (-1.0, 1.0):
        pos, half = list(centre), [0.005, 0.005, 0.005]
        pos[a] += sign * (BAR_HALF - 0.01)
        pos[s] -= standoff / 2
        half[s] = standoff / 2
        geoms.append(box(body, half, pos, rgba))
    point_site(body, site_name, centre)
    return geoms


def _joint(
    body: mujoco.MjsBody,
    name: str,
    kind: mujoco.mjtJoint,
    axis: Vec3,
    upper: float,
    damping: float,
    frictionloss: float,
    armature: float,
) -> str:
    """A joint with range 0..``upper`` (m, or rad for hinges whatever unit the spec's compiler reads angles in)."""
    if kind == _HINGE and body.compiler.degree:
        upper = math.degrees(upper)
    body.add_joint(
        name=name,
        type=kind,
        axis=list(axis),
        range=[0.0, upper],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        damping=damping,
        frictionloss=frictionloss,
        armature=armature,
    )
    return name


@dataclass(frozen=True)
class Table:
    """A table: a top slab on four legs; its top surface at ``height`` above the body origin."""

    category: str = "table"
    size: tuple[float, float] = (0.80, 1.20)  # top extents x, y
    rgba: RGBA = LIGHT_WOOD
    leg_rgba: RGBA = WOOD
    height: float = TABLE_HEIGHT
    thickness: float = 0.04
    leg: float = 0.025  # half width of a square leg

    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        body = add_root(spec, name, pos, yaw, movable=False)
        hx, hy = self.size[0] / 2, self.size[1] / 2
        top_z = self.height - self.thickness / 2
        box(body, (hx, hy, self.thickness / 2), (0.0, 0.0, top_z), colour_or(rgba, self.rgba))
        leg_half_z = (self.height - self.thickness) / 2
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                pos_leg = (sx * (hx - 0.05), sy * (hy - 0.05), leg_half_z)
                box(body, (self.leg, self.leg, leg_half_z), pos_leg, self.leg_rgba)
        top = top_site(body, f"{name}_top", (hx, hy), self.height)
        return _fixture(name, self.category, _centred(hx, hy), self.height, top)


@dataclass(frozen=True)
class Floor:
    """The ground plane (its top at the body origin); footprint 0, since nothing is laid out against it."""

    half_size: float = 5.0
    rgba: RGBA = FLOOR

    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        body = add_root(spec, name, pos, yaw, movable=False)
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[self.half_size, self.half_size, 0.1],
            rgba=list(colour_or(rgba, self.rgba)),
        )
        top = top_site(body, f"{name}_top", (self.half_size, self.half_size), 0.0)
        return _fixture(name, "floor", _centred(0.0, 0.0), 0.0, top)


#: Drawer names, bottom first, and the region each one holds.
DRAWERS = (("bottom", "bottom_region"), ("middle", "middle_region"), ("top", "top_region"))


@dataclass(frozen=True)
class Cabinet:
    """A cabinet of three sliding drawers (bottom, middle, top), fronts at +x, on a plinth.

    Each drawer is an open box on a slide joint; its region site fills the box and moves
    with it. Drawers do not collide with the carcass (MuJoCo filters parent-child
    contacts); the joint limits keep them in. The plinth lifts the bottom handle high
    enough that a hand grasping it from the front (fingers closing vertically, the
    hand's 20 cm length upright) clears the table.
    """

    category: str = "cabinet"
    rgba: RGBA = WOOD
    handle_rgba: RGBA = METAL
    width: float = 0.30  # y
    depth: float = 0.26  # x
    bay: float = 0.10  # inner height of each drawer bay
    board: float = 0.015
    plinth: float = 0.06  # height of the kick space under the bottom drawer
    drawer_mass: float = 0.5
    travel: float = DRAWER_TRAVEL
    open_at: float = DRAWER_OPEN_AT
    closed_at: float = DRAWER_CLOSED_AT
    #: Where the drawers face in the fixture's own frame, from +x (rad). LIBERO's cabinet assets face -y, and its
    #: files' yaws are written for that: -pi/2 makes the same yaw face the same way here.
    front_yaw: float = 0.0
    standoff: float = BAR_STANDOFF  # how far a handle bar's centre stands off its drawer's front

    @property
    def shelving(self) -> Shelving:
        return Shelving(
            self.depth / 2,
            self.width / 2,
            tuple(self.plinth + i * (self.bay + self.board) for i in range(4)),
            self.board,
        )

    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        root = add_root(spec, name, pos, yaw, movable=False)
        body = root.add_body(name=f"{name}_front", quat=list(yaw_quat(self.front_yaw))) if self.front_yaw else root
        colour = colour_or(rgba, self.rgba)
        carcass = self.shelving
        add_shelving(body, carcass, colour)
        regions, articulations, extra = {}, {}, {}
        for level, (drawer, region) in enumerate(DRAWERS):
            regions[region] = f"{name}_{region}"
            articulations[region] = self._drawer(
                body, f"{name}_{drawer}_drawer", regions[region], carcass.bay(level)[0], colour
            )
            extra[f"{region}_handle_width"] = 2 * BAR_RADIUS
        top, sides = _top_and_side(body, name, (self.depth / 2, self.width / 2), carcass.height)
        outline = (-self.depth / 2, -self.width / 2, self.depth / 2 + self.standoff + BAR_RADIUS, self.width / 2)
        return _fixture(
            name,
            self.category,
            turned_outline(outline, self.front_yaw),  # handles included
            carcass.height,
            top,
            {**regions, **sides},
            articulations,
            extra,
        )

    def _drawer(self, cabinet: mujoco.MjsBody, prefix: str, region: str, z0: float, colour: RGBA) -> Articulation:
        """Add drawer ``prefix`` (region site ``region`` inside it) to the bay starting at height ``z0``."""
        front, gap, back_x = 0.015, 0.003, -self.depth / 2 + self.board + 0.005
        body = cabinet.add_body(name=prefix, pos=[0.0, 0.0, z0])
        joint = _joint(body, f"{prefix}_joint", _SLIDE, (1.0, 0.0, 0.0), self.travel, 10.0, 2.0, 0.05)
        front_x = self.depth / 2 - front
        box_c = Container((front_x - back_x) / 2, self.width / 2 - self.board - 2 * gap, self.bay - 0.015, 0.008, 0.008)
        centre_x = (front_x + back_x) / 2
        geoms = add_container(body, box_c, colour, (centre_x, 0.0, gap))
        panel_half = (front / 2, self.width / 2 - self.board - gap, self.bay / 2 - gap)
        geoms.append(box(body, panel_half, (front_x + front / 2, 0.0, self.bay / 2), colour))
        handle = f"{prefix}_handle"
        bar = (self.depth / 2 + self.standoff, 0.0, self.bay / 2)
        geoms += add_bar(body, handle, bar, "y", "x", self.handle_rgba, self.standoff)
        distribute_mass(geoms, self.drawer_mass)
        half, centre = box_c.inner_region()
        region_site(body, region, half, (centre_x, 0.0, centre[2] + gap))
        return Articulation(joint, "drawer", self.open_at, self.closed_at, handle, self.standoff)


@dataclass(frozen=True)
class Stove:
    """A flat single-burner stove with a rotary knob at the front (+x) corner on its -y side.

    The knob turns about z; a lever on it points along +x at 0 and swings toward +y as
    the knob turns on, so a gripper turns it by pushing the lever's tip sideways.
    """

    rgba: RGBA = (0.20, 0.20, 0.22, 1.0)
    burner_rgba: RGBA = (0.45, 0.10, 0.08, 1.0)
    size: float = 0.26  # square base side
    base: float = 0.025  # base thickness
    burner_radius: float = 0.075

    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        body = add_root(spec, name, pos, yaw, movable=False)
        half, burner_top = self.size / 2, self.base + 0.006
        box(body, (half, half, self.base / 2), (0.0, 0.0, self.base / 2), colour_or(rgba, self.rgba))
        cylinder(body, self.burner_radius, self.base, burner_top, self.burner_rgba, (-0.02, 0.0))
        cook_half = 0.8 * self.burner_radius * math.sqrt(0.5)
        cook_z = (self.base, burner_top + 0.06)  # from the base's top, through the burner plate
        cook = region_site(
            body,
            f"{name}_cook_region",
            (cook_half, cook_half, (cook_z[1] - cook_z[0]) / 2),
            (-0.02, 0.0, sum(cook_z) / 2),
        )
        knob = self._knob(body, name)
        top = top_site(body, f"{name}_top", (half, half), burner_top)
        return _fixture(
            name,
            "stove",
            _centred(half, half),
            self.base + KNOB_HEIGHT,
            top,
            {"cook_region": cook},
            {"knob": knob},
            {"knob_lever_width": 0.01},
        )

    def _knob(self, stove: mujoco.MjsBody, name: str) -> Articulation:
        half = self.size / 2
        body = stove.add_body(name=f"{name}_knob", pos=[half - 0.045, -(half - 0.04), self.base])
        joint = _joint(body, f"{name}_knob_joint", _HINGE, (0.0, 0.0, 1.0), math.pi / 2, 0.002, 0.02, 0.0005)
        lever = (0.03, 0.0, 0.012)
        geoms = [cylinder(body, 0.015, 0.0, KNOB_HEIGHT, DARK), box(body, (0.02, 0.005, 0.008), lever, METAL)]
        distribute_mass(geoms, 0.03)
        handle = f"{name}_knob_handle"
        point_site(body, handle, (0.04, 0.0, 0.012))
        return Articulation(joint, "knob", 0.5, 0.1, handle)


@dataclass(frozen=True)
class Microwave:
    """A microwave: a box open at +x, a control panel on its +y side and a door hinged on its -y edge.

    The door swings outward (toward +x) about a vertical hinge; a vertical handle bar on
    its free end can be grasped from above, fingers closing along y.
    """

    rgba: RGBA = WHITE
    door_rgba: RGBA = (0.15, 0.15, 0.17, 1.0)
    width: float = 0.44  # y
    depth: float = 0.30  # x
    height: float = 0.26
    board: float = 0.015
    panel: float = 0.10  # control panel width (y)
    door: float = 0.02  # door thickness
    swing: float = 1.9  # rad the door opens to
    open_at: float = 1.0
    closed_at: float = 0.05
    standoff: float = BAR_STANDOFF  # how far the handle bar's centre stands off the door
    #: Where the door faces in the fixture's own frame, from +x (rad); LIBERO's microwave faces -y (see ``Cabinet``).
    front_yaw: float = 0.0

    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        root = add_root(spec, name, pos, yaw, movable=False)
        body = root.add_body(name=f"{name}_front", quat=list(yaw_quat(self.front_yaw))) if self.front_yaw else root
        colour = colour_or(rgba, self.rgba)
        b, hx, hy = self.board, self.depth / 2, self.width / 2
        carcass = Shelving(hx, hy, (0.0, self.height - b), b)
        add_shelving(body, carcass, colour)
        cavity_right = hy - b - self.panel  # y of the panel's inside face
        box(
            body,
            (hx, self.panel / 2, self.height / 2 - b),
            (0.0, cavity_right + self.panel / 2, self.height / 2),
            colour,
        )
        z0, z1 = 0.0, carcass.bay(0)[1]  # through the bottom board, up to the top one
        heat = region_site(
            body,
            f"{name}_heating_region",
            (hx - b / 2, (cavity_right + hy - b) / 2, (z1 - z0) / 2),
            (b / 2, (cavity_right - hy + b) / 2, (z0 + z1) / 2),
        )
        door = self._door(body, name, cavity_right + hy)
        top, sides = _top_and_side(body, name, (hx, hy), self.height)
        return _fixture(
            name,
            "microwave",
            turned_outline((-hx, -hy, hx + self.door + self.standoff + BAR_RADIUS, hy), self.front_yaw),  # handle in
            self.height,
            top,
            {"heating_region": heat, **sides},
            {"door": door},
            {"door_handle_width": 2 * BAR_RADIUS},
        )

    def _door(self, microwave: mujoco.MjsBody, name: str, length: float) -> Articulation:
        """A door of ``length`` (y) from the hinge at the front -y corner; opens with positive angle."""
        thick = self.door
        body = microwave.add_body(name=f"{name}_door", pos=[self.depth / 2, -self.width / 2, 0.0])
        joint = _joint(body, f"{name}_door_joint", _HINGE, (0.0, 0.0, -1.0), self.swing, 0.3, 0.3, 0.01)
        geoms = [
            box(
                body,
                (thick / 2, length / 2, self.height / 2 - 0.003),
                (thick / 2, length / 2, self.height / 2),
                self.door_rgba,
            )
        ]
        handle = f"{name}_door_handle"
        bar = (thick + self.standoff, length - 0.03, self.height / 2)
        geoms += add_bar(body, handle, bar, "z", "x", METAL, self.standoff)
        distribute_mass(geoms, 0.8)
        return Articulation(joint, "door", self.open_at, self.closed_at, handle, self.standoff)


@dataclass(frozen=True)
class Shelf:
    """A two-layer shelf open at +x: ``bottom_region`` and ``top_region`` are its two bays."""

    category: str = "shelf"
    rgba: RGBA = WOOD
    width: float = 0.36  # y
    depth: float = 0.22  # x
    bay: float = 0.185
    board: float = 0.015

    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        body = add_root(spec, name, pos, yaw, movable=False)
        s = Shelving(self.depth / 2, self.width / 2, tuple(i * (self.bay + self.board) for i in range(3)), self.board)
        add_shelving(body, s, colour_or(rgba, self.rgba))
        regions = {
            region: region_site(body, f"{name}_{region}", *s.bay_region(i))
            for i, region in enumerate(("bottom_region", "top_region"))
        }
        top, sides = _top_and_side(body, name, (s.half_x, s.half_y), s.height)
        return _fixture(name, self.category, _centred(s.half_x, s.half_y), s.height, top, {**regions, **sides})


@dataclass(frozen=True)
class WineRack:
    """A low open rack; its top board has two rails along y that cradle a bottle lying on it (``top_region``, whose
    box reaches up to where a lying bottle's bottom centre rests: its radius above the rails)."""

    rgba: RGBA = WOOD
    width: float = 0.30  # y
    depth: float = 0.16  # x
    height: float = 0.22
    board: float = 0.015
    rail: float = 0.008  # rail radius
    cradled: float = 0.045  # radius (m) of the widest bottle the rails cradle: LIBERO's wine bottle is 3.7 cm

    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        body = add_root(spec, name, pos, yaw, movable=False)
        colour = colour_or(rgba, self.rgba)
        b = self.board
        s = Shelving(self.depth / 2, self.width / 2, (0.0, self.height / 2 - b / 2, self.height - b), b, back=False)
        add_shelving(body, s, colour)
        for sign in (-1.0, 1.0):
            capsule(
                body,
                self.rail,
                self.width / 2 - b - self.rail,
                (sign * 0.05, 0.0, self.height + self.rail),
                "y",
                colour,
            )
        half = (self.depth / 2, self.width / 2 - b)
        region = top_site(body, f"{name}_top_region", half, self.height, self.height + 2 * self.rail + self.cradled)
        top = top_site(body, f"{name}_top", half, self.height)
        return _fixture(name, "wine_rack", _centred(*half), self.height + 2 * self.rail, top, {"top_region": region})


#: Desk caddy compartments: the back one spans the width (books stand in it); the front is split in three.
CADDY_SPLIT_X = 0.0  # x of the divider between back and front compartments
CADDY_SPLIT_Y = 0.048  # |y| of the dividers between the front compartments


@dataclass(frozen=True)
class DeskCaddy:
    """An open desk organiser: ``back_contain_region`` across its back, and left (+y), front and right (-y)
    compartments along its front (+x)."""

    rgba: RGBA = (0.30, 0.30, 0.33, 1.0)
    size: tuple[float, float, float] = (0.16, 0.30, 0.09)

    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        body = add_root(spec, name, pos, yaw, movable=False)
        colour = colour_or(rgba, self.rgba)
        c = Container(self.size[0] / 2, self.size[1] / 2, self.size[2], 0.006, 0.006)
        add_container(body, c, colour)
        hx, hy = c.inner_half
        w, sx, sy = c.wall / 2, CADDY_SPLIT_X, CADDY_SPLIT_Y
        add_divider(body, c, "y", sx, (-hy, hy), colour)
        for sign in (-1.0, 1.0):
            add_divider(body, c, "x", sign * sy, (sx + w, hx), colour)
        layout = {
            "back_contain_region": ((-hx, sx - w), (-hy, hy)),
            "left_contain_region": ((sx + w, hx), (sy + w, hy)),
            "front_contain_region": ((sx + w, hx), (-sy + w, sy - w)),
            "right_contain_region": ((sx + w, hx), (-hy, -sy - w)),
        }
        regions = {key: compartment_site(body, f"{name}_{key}", c, xs, ys) for key, (xs, ys) in layout.items()}
        top = top_site(body, f"{name}_top", c.inner_half, c.floor, c.height)
        return _fixture(name, "desk_caddy", _centred(c.half_x, c.half_y), c.height, top, regions)
