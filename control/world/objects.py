"""Movable objects: the things a task picks up, pushes and puts somewhere.

Each object is a root body with a free joint ``<name>_joint`` whose origin is the
centre of its bottom, built only from boxes, cylinders and capsules: MuJoCo collides a
mesh as its convex hull, which would fill a bowl in. Shapes are a handful of
parameterised kinds, each a frozen dataclass whose instances are ``PartBuilder``s, so
the catalog can say "an akita black bowl is a 12 cm bowl, black" in one line:

* ``Box``: blocks, food cartons (optionally a gable ridge) and books (standing up);
* ``Vessel``: any open container grasped by its rim (bowl, plate, ramekin, basket,
  tray, bowl drainer), optionally defining ``contain_region`` or ``left_region`` /
  ``right_region``;
* ``Mug`` (container + loop handle, grasped by its body), ``HandledPot`` (container +
  straight handle, grasped by the handle: pot, frying pan), ``Can``, ``Bottle``
  (grasped by the body when the hand clears the neck, else by the neck), ``MokaPot``.

Every object carries a grasp hint for scripted experts: a ``<name>_grasp`` site where
the finger pads should centre for a top-down grasp, ``extra["grasp_width"]`` (distance
between the faces the fingers close on, <= 7 cm) and ``extra["grasp_yaw"]`` (gripper yaw
in the object frame; fingers close along ``(-sin(yaw), cos(yaw))``, see ``geometry``).
Masses are those of the real things, lightened where a full one would strain a
70 N friction grasp (a wine bottle is 0.6 kg, not 1.3 kg); with the Panda's finger
geometry every object lifts from its hint with 35 N of squeeze or less (most with 5 N).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import mujoco

from roboreel.control.world.geometry import (
    DARK,
    LIGHT_WOOD,
    METAL,
    RED,
    RGBA,
    WHITE,
    Container,
    GraspHint,
    add_container,
    add_divider,
    add_root,
    box,
    capsule,
    collision_only,
    colour_or,
    compartment_site,
    cylinder,
    distribute_mass,
    drawn_only,
    grasp_hint,
    point_site,
    reachable,
    region_site,
    rim_grasp,
    top_down_height,
    top_site,
)
from roboreel.control.world.parts import Part

#: Density (kg/m^3) of a solid block when no mass is given: a 4 cm cube weighs 58 g.
BLOCK_DENSITY = 900.0
#: Handles on mugs and pots: bar thickness (m).
HANDLE_BAR = 0.012


def _finish(
    body: mujoco.MjsBody,
    name: str,
    category: str,
    geoms: list[mujoco.MjsGeom],
    mass: float,
    hint: GraspHint,
    top: str,
    footprint: float,
    height: float,
    regions: dict[str, str] | None = None,
    outline: tuple[float, float, float, float] | None = None,
) -> Part:
    """Set the mass, add the grasp hint and describe the object (``outline``: its base, if it is a box)."""
    distribute_mass(geoms, mass)
    grasp_sites, extra = grasp_hint(body, name, hint)
    return Part(
        name=name,
        category=category,
        body=body.name,
        movable=True,
        footprint=footprint,
        height=height,
        top_site=top,
        regions={"top": top, **(regions or {})},
        grasp_sites=grasp_sites,
        extra=extra,
        outline=outline,
    )


def _container_top(body: mujoco.MjsBody, name: str, c: Container) -> str:
    """The top site of a container: its inside, from the floor to above the rim (``On(x, bowl)``)."""
    return top_site(body, f"{name}_top", c.inner_half, c.floor, c.height)


@dataclass(frozen=True)
class Box:
    """A solid box: a block, a food carton (``ridge`` > 0 adds a gable top) or a standing book.

    Grasped from above across its narrower horizontal side.
    """

    category: str
    size: tuple[float, float, float]  # full extents x, y, z (m)
    rgba: RGBA = RED
    mass: float | None = None  # kg; None: BLOCK_DENSITY times the volume
    ridge: float = 0.0  # height of a gable ridge along x on top (milk cartons)

    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        body = add_root(spec, name, pos, yaw, movable=True)
        colour = colour_or(rgba, self.rgba)
        sx, sy, sz = self.size
        geoms = [box(body, (sx / 2, sy / 2, sz / 2), (0.0, 0.0, sz / 2), colour)]
        if self.ridge > 0:
            geoms.append(box(body, (sx / 2, sy / 4, self.ridge / 2), (0.0, 0.0, sz + self.ridge / 2), colour))
        height = sz + self.ridge
        hint = GraspHint((0.0, 0.0, top_down_height(0.0, sz, height)), min(sx, sy), 0.0 if sy <= sx else math.pi / 2)
        mass = self.mass if self.mass is not None else BLOCK_DENSITY * sx * sy * sz
        top = top_site(body, f"{name}_top", (sx / 2, sy / 2), sz)
        outline = (-sx / 2, -sy / 2, sx / 2, sy / 2)
        part = _finish(body, name, self.category, geoms, mass, hint, top, math.hypot(sx, sy) / 2, height, None, outline)
        if abs(sx - sy) < 1e-3 and self.ridge == 0:
            # A square block is gripped the same across either pair of faces: an expert may turn the fingers
            # by a quarter turn to keep them off a neighbour.
            part.extra["finger_symmetry"] = math.pi / 2
        return part


@dataclass(frozen=True)
class Vessel:
    """An open container grasped from above by its +x wall at the rim (off the divider, if it has one).

    ``regions="contain"`` adds ``contain_region`` (the inside); ``"left_right"`` adds a
    divider along x and ``left_region`` (+y half) / ``right_region`` (-y half).
    """

    category: str
    shape: Container
    mass: float
    rgba: RGBA = WHITE
    regions: Literal["", "contain", "left_right"] = ""

    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        body = add_root(spec, name, pos, yaw, movable=True)
        colour = colour_or(rgba, self.rgba)
        c = self.shape
        geoms = add_container(body, c, colour)
        regions, grasp_y = {}, 0.0
        if self.regions == "contain":
            half, centre = c.inner_region()
            regions["contain_region"] = region_site(body, f"{name}_contain_region", half, centre)
        elif self.regions == "left_right":
            hx, hy = c.inner_half
            geoms.append(add_divider(body, c, "x", 0.0, (-hx, hx), colour))
            for local, ys in (("left_region", (c.wall / 2, hy)), ("right_region", (-hy, -c.wall / 2))):
                regions[local] = compartment_site(body, f"{name}_{local}", c, (-hx, hx), ys)
            grasp_y = hy / 2  # off the divider, which meets the +x wall at y = 0
        top = _container_top(body, name, c)
        hint = rim_grasp(c, grasp_y)
        outline = None if c.is_round else (-c.half_x, -c.half_y, c.half_x, c.half_y)
        part = _finish(
            body, name, self.category, geoms, self.mass, hint, top, c.outer_radius, c.height, regions, outline
        )
        if c.is_round and self.regions != "left_right":
            # The rim grasp sits on one wall; turned by a multiple of this angle it sits on another one just the
            # same, so an expert may take the bowl by whichever side suits where it goes.
            part.extra["grasp_symmetry"] = 2 * math.pi / c.segments
        return part


@dataclass(frozen=True)
class Mug:
    """A round cup with a loop handle on +x, grasped from above across its body (fingers along y).

    Its body collides as a solid cylinder (nothing is ever put in a mug), as LIBERO's mug meshes collide as their
    convex hulls; the hollow walls are drawn only. The twelve wall boxes meet in seams where the finger pads land,
    and MuJoCo's box-box contact at a seam pushed a closing pad through the wall within one 2 ms step (a 6 cm mug
    was carried askew and thrown off the plate in 8 of 10 seeds; 0 of 10 as a cylinder)."""

    radius: float = 0.032  # outer, across flats
    height: float = 0.085
    mass: float = 0.22
    rgba: RGBA = WHITE
    wall: float = 0.005

    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        body = add_root(spec, name, pos, yaw, movable=True)
        colour = colour_or(rgba, self.rgba)
        c = Container(self.radius, self.radius, self.height, self.wall, 0.008, segments=12)
        drawn_only(add_container(body, c, colour))
        geoms = [collision_only(cylinder(body, self.radius, 0.0, self.height, colour)), *self._handle(body, colour)]
        hint = GraspHint((0.0, 0.0, top_down_height(0.0, self.height, self.height)), 2 * self.radius, 0.0)
        top = _container_top(body, name, c)
        return _finish(body, name, "mug", geoms, self.mass, hint, top, self.radius + 0.03, self.height)

    def _handle(self, body: mujoco.MjsBody, colour: RGBA) -> list[mujoco.MjsGeom]:
        reach, half = 0.025, HANDLE_BAR / 2
        x_out = self.radius + reach - half
        z_lo, z_hi = 0.25 * self.height, 0.75 * self.height
        arms = [
            box(body, (reach / 2, half, half), (self.radius + reach / 2 - half, 0.0, z), colour) for z in (z_lo, z_hi)
        ]
        return [*arms, box(body, (half, half, (z_hi - z_lo) / 2 + half), (x_out, 0.0, (z_lo + z_hi) / 2), colour)]


@dataclass(frozen=True)
class HandledPot:
    """A round container with a straight handle along +x just under the rim, grasped by the handle (fingers along y)."""

    category: str
    shape: Container
    handle_length: float
    mass: float
    rgba: RGBA = METAL
    handle_rgba: RGBA = DARK
    handle_width: float = 0.022

    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        body = add_root(spec, name, pos, yaw, movable=True)
        c = self.shape
        geoms = add_container(body, c, colour_or(rgba, self.rgba))
        z = c.height - HANDLE_BAR / 2 - 0.004
        x_mid = c.half_x + self.handle_length / 2 - 0.003  # 3 mm into the wall, so the handle is attached
        geoms.append(
            box(
                body, (self.handle_length / 2, self.handle_width / 2, HANDLE_BAR / 2), (x_mid, 0.0, z), self.handle_rgba
            )
        )
        hint = GraspHint((c.half_x + 0.5 * self.handle_length, 0.0, z), self.handle_width, 0.0)
        top = _container_top(body, name, c)
        footprint = c.outer_radius + self.handle_length
        outline = (-c.outer_radius, -c.outer_radius, c.half_x + self.handle_length, c.outer_radius)  # pan + handle
        part = _finish(body, name, self.category, geoms, self.mass, hint, top, footprint, c.height, None, outline)
        # Its rim, opposite the handle (and, turned, anywhere round it): for when the handle points out of reach.
        rim = rim_grasp(c)
        part.grasp_sites["rim"] = point_site(body, f"{name}_rim", (-rim.pos[0], rim.pos[1], rim.pos[2]))
        part.extra.update(rim_grasp_width=rim.width, rim_grasp_yaw=rim.yaw, rim_grasp_symmetry=2 * math.pi / c.segments)
        return part


@dataclass(frozen=True)
class Can:
    """A cylinder (soup can), grasped from above across its body."""

    radius: float = 0.033
    height: float = 0.10
    mass: float = 0.25
    rgba: RGBA = RED

    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        body = add_root(spec, name, pos, yaw, movable=True)
        geoms = [cylinder(body, self.radius, 0.0, self.height, colour_or(rgba, self.rgba))]
        hint = GraspHint((0.0, 0.0, top_down_height(0.0, self.height, self.height)), 2 * self.radius, 0.0)
        half = self.radius * math.sqrt(0.5)
        top = top_site(body, f"{name}_top", (half, half), self.height)
        return _finish(body, name, "can", geoms, self.mass, hint, top, self.radius, self.height)


@dataclass(frozen=True)
class Bottle:
    """A cylindrical body, a shoulder, a neck and a cap.

    Grasped from above across the body when it is narrow enough and the hand clears
    the neck and cap above it; otherwise across the neck (wine bottles).
    """

    body_radius: float = 0.03
    body_height: float = 0.14
    neck_radius: float = 0.012
    neck_height: float = 0.02
    mass: float = 0.3
    rgba: RGBA = RED
    cap_rgba: RGBA = WHITE
    shoulder_height: float = 0.01
    cap_height: float = 0.015

    @property
    def height(self) -> float:
        return self.body_height + self.shoulder_height + self.neck_height + self.cap_height

    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        body = add_root(spec, name, pos, yaw, movable=True)
        colour = colour_or(rgba, self.rgba)
        z_shoulder = self.body_height + self.shoulder_height
        z_neck = z_shoulder + self.neck_height
        geoms = [
            cylinder(body, self.body_radius, 0.0, self.body_height, colour),
            cylinder(body, (self.body_radius + self.neck_radius) / 2, self.body_height, z_shoulder, colour),
            cylinder(body, self.neck_radius, z_shoulder, z_neck, colour),
            cylinder(body, self.neck_radius * 1.15, z_neck, self.height, self.cap_rgba),
        ]
        half = self.neck_radius * 1.15 * math.sqrt(0.5)
        top = top_site(body, f"{name}_top", (half, half), self.height)
        return _finish(
            body, name, "bottle", geoms, self.mass, self._grasp(z_shoulder, z_neck), top, self.body_radius, self.height
        )

    def _grasp(self, z_shoulder: float, z_neck: float) -> GraspHint:
        if 2 * self.body_radius <= 0.07 and reachable(0.0, self.body_height, self.height):
            z = top_down_height(0.0, self.body_height, self.height)
            return GraspHint((0.0, 0.0, z), 2 * self.body_radius, 0.0)
        if not reachable(z_shoulder, z_neck, self.height):
            raise ValueError("bottle has neither a graspable body nor a graspable neck")
        return GraspHint((0.0, 0.0, top_down_height(z_shoulder, z_neck, self.height)), 2 * self.neck_radius, 0.0)


@dataclass(frozen=True)
class MokaPot:
    """A stovetop coffee maker: wide base, narrow waist, upper chamber with a spout (+x) and handle (-x).

    Grasped from above across the upper chamber (fingers along y, clear of spout and handle).
    """

    mass: float = 0.35
    rgba: RGBA = (0.70, 0.70, 0.72, 1.0)
    handle_rgba: RGBA = DARK

    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        body = add_root(spec, name, pos, yaw, movable=True)
        colour = colour_or(rgba, self.rgba)
        r_top, z_waist, z_upper, z_lid, height = 0.033, 0.065, 0.08, 0.15, 0.165
        geoms = [
            cylinder(body, 0.04, 0.0, z_waist, colour),
            cylinder(body, 0.027, z_waist, z_upper, colour),
            cylinder(body, r_top, z_upper, z_lid, colour),
            cylinder(body, 0.01, z_lid, height, self.handle_rgba),
            box(body, (0.012, 0.006, 0.01), (r_top + 0.008, 0.0, z_lid - 0.012), colour),  # spout
            capsule(body, 0.007, 0.022, (-r_top - 0.025, 0.0, 0.115), "z", self.handle_rgba),  # grip
            box(body, (0.014, 0.006, 0.005), (-r_top - 0.012, 0.0, 0.14), self.handle_rgba),  # upper arm
            box(body, (0.014, 0.006, 0.005), (-r_top - 0.012, 0.0, 0.09), self.handle_rgba),  # lower arm
        ]
        hint = GraspHint((0.0, 0.0, top_down_height(z_upper, z_lid, height)), 2 * r_top, 0.0)
        top = top_site(body, f"{name}_top", (0.02, 0.02), height)
        return _finish(body, name, "moka_pot", geoms, self.mass, hint, top, r_top + 0.035, height)


# Factories: the shapes with their usual proportions; the catalog picks sizes and colours per category.


def block(size: tuple[float, float, float] = (0.04, 0.04, 0.04), rgba: RGBA = RED, mass: float | None = None) -> Box:
    """A solid block of full extents ``size`` (a 4 cm cube by default, 58 g)."""
    return Box("block", size, rgba, mass)


def carton(size: tuple[float, float, float], rgba: RGBA, mass: float, ridge: float = 0.0) -> Box:
    """A food carton (cream cheese, butter, milk: ``ridge`` for a gable top)."""
    return Box("box", size, rgba, mass, ridge)


def book(size: tuple[float, float, float] = (0.035, 0.12, 0.16), rgba: RGBA = DARK, mass: float = 0.25) -> Box:
    """A book standing on its bottom edge, spine along y; grasped across its thickness (x)."""
    return Box("book", size, rgba, mass)


def bowl(
    radius: float = 0.06, height: float = 0.05, rgba: RGBA = WHITE, mass: float = 0.15, category: str = "bowl"
) -> Vessel:
    """A round bowl, ``radius`` to the outside of its wall (6 mm walls)."""
    return Vessel(category, Container(radius, radius, height, 0.006, 0.008, segments=10), mass, rgba)


def plate(radius: float = 0.09, rgba: RGBA = WHITE, mass: float = 0.2) -> Vessel:
    """A flat plate with a 2.5 cm rim."""
    return Vessel("plate", Container(radius, radius, 0.025, 0.006, 0.008, segments=16), mass, rgba)


def basket(size: tuple[float, float, float] = (0.24, 0.18, 0.10), rgba: RGBA = LIGHT_WOOD, mass: float = 0.3) -> Vessel:
    """A rectangular basket with ``contain_region``."""
    return Vessel("basket", Container(size[0] / 2, size[1] / 2, size[2], 0.008, 0.008), mass, rgba, "contain")


def tray(size: tuple[float, float, float] = (0.30, 0.22, 0.035), rgba: RGBA = LIGHT_WOOD, mass: float = 0.35) -> Vessel:
    """A shallow rectangular tray with ``contain_region``."""
    return Vessel("tray", Container(size[0] / 2, size[1] / 2, size[2], 0.01, 0.01), mass, rgba, "contain")


def bowl_drainer(
    size: tuple[float, float, float] = (0.26, 0.20, 0.08), rgba: RGBA = WHITE, mass: float = 0.35
) -> Vessel:
    """A rectangular drainer split along x into ``left_region`` (+y) and ``right_region`` (-y)."""
    return Vessel("bowl_drainer", Container(size[0] / 2, size[1] / 2, size[2], 0.006, 0.008), mass, rgba, "left_right")


def pot(radius: float = 0.075, height: float = 0.08, rgba: RGBA = METAL, mass: float = 0.25) -> HandledPot:
    """A saucepan with a 12 cm handle."""
    return HandledPot("pot", Container(radius, radius, height, 0.005, 0.006, segments=12), 0.12, mass, rgba)


def frying_pan(radius: float = 0.10, rgba: RGBA = DARK, mass: float = 0.3) -> HandledPot:
    """A shallow pan with a 15 cm handle."""
    return HandledPot("pan", Container(radius, radius, 0.04, 0.005, 0.006, segments=16), 0.15, mass, rgba)


def wine_bottle(rgba: RGBA = (0.15, 0.30, 0.15, 1.0), mass: float = 0.6) -> Bottle:
    """A 30 cm wine bottle, too wide for the gripper at the body: grasped at the neck."""
    return Bottle(0.037, 0.19, 0.014, 0.08, mass, rgba, (0.45, 0.1, 0.1, 1.0), shoulder_height=0.03)
