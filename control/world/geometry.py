"""Shared pieces every object and fixture builder is made of.

MuJoCo collides a mesh as its convex hull, so anything hollow (a bowl, a drawer, a
basket) has to be a compound of primitives. The helpers here are those primitives and
the few compounds several parts share, so each builder describes *what* it is (a
round container 12 cm across with a handle) rather than repeating box arithmetic:

* ``add_root`` makes the part's root body with the conventions of ``parts.py``
  (origin at the bottom centre, a free joint ``<name>_joint`` for objects, a mocap
  body for fixtures);
* ``box`` / ``cylinder`` / ``capsule`` add collision geoms with contact settings that
  suit the Panda's fingers (friction 1, torsional friction via condim 4);
* ``Container`` + ``add_container`` build any open-topped container (floor + walls),
  rectangular or round; bowls, plates, mugs, pots, pans, baskets, trays, drainers,
  caddies and drawers are all one of these plus extras;
* ``region_site`` / ``top_site`` / ``grasp_hint`` add the invisible sites predicates
  and scripted experts look up by name. Region boxes reach down through the floor or
  board that bounds them (and top sites 1 cm under the surface), so the origin of an
  object resting in a region (its bottom centre) is strictly inside the box;
* ``distribute_mass`` gives a body a total mass split over its geoms by volume, so
  densities never have to be guessed per piece.

Grasp hint convention: ``grasp_yaw`` is the yaw (about z, in the part's frame) of a
top-down gripper whose fingers close along its own y axis, i.e. the fingers close
along the part-frame direction ``(-sin(grasp_yaw), cos(grasp_yaw), 0)``; ``grasp_width``
is the distance between the two faces the fingers close on; ``finger_symmetry`` (where
present) is the turn of the finger axis about the vertical that grips the part just the same
(a quarter turn for a square block).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import mujoco

RGBA = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]

#: The palette shared by objects and fixtures (catalog entries pick their own colours on top).
WHITE: RGBA = (0.92, 0.92, 0.90, 1.0)
DARK: RGBA = (0.11, 0.11, 0.11, 1.0)
METAL: RGBA = (0.58, 0.58, 0.61, 1.0)
RED: RGBA = (0.80, 0.15, 0.12, 1.0)
GREEN: RGBA = (0.15, 0.65, 0.25, 1.0)
BLUE: RGBA = (0.15, 0.30, 0.80, 1.0)
YELLOW: RGBA = (0.90, 0.78, 0.15, 1.0)
WOOD: RGBA = (0.55, 0.38, 0.22, 1.0)
LIGHT_WOOD: RGBA = (0.72, 0.55, 0.36, 1.0)

#: Friction for everything a gripper touches: sliding 1.0, small torsional and rolling terms.
FRICTION = (1.0, 0.005, 0.0001)
#: condim 4 adds torsional friction, which keeps a grasped object from spinning between the pads.
CONDIM = 4

#: Region and top sites: invisible (alpha 0) and in group 3, which normal renders hide.
SITE_GROUP = 3
SITE_RGBA = (0.0, 1.0, 0.0, 0.0)
#: A top site reaches this far below the support surface and this far above it (or above the rim), so the
#: origin of an object resting on the part (its bottom centre) lies strictly inside the box.
TOP_BELOW = 0.01
TOP_ABOVE = 0.03
#: Height of the finger pads' centre below a rim grasped from above (pads are ~1.8 cm tall).
PAD_DEPTH = 0.012
#: Half the height of the Panda's finger pads.
PAD_HALF = 0.00925
#: Clearance kept between the pads and a ledge under the gripped section (a bottle's shoulder).
PAD_MARGIN = 0.003
#: How far the pads' centre may go below the highest point of a part before the hand would hit it: the Panda
#: hand's underside is 3.7 cm above the pads' centre (the TCP); 5 mm margin.
FINGER_REACH = 0.032

_BOX = mujoco.mjtGeom.mjGEOM_BOX
_CYLINDER = mujoco.mjtGeom.mjGEOM_CYLINDER
_CAPSULE = mujoco.mjtGeom.mjGEOM_CAPSULE
_AXIS_QUAT = {
    "x": (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0),
    "y": (math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0),
    "z": (1.0, 0.0, 0.0, 0.0),
}


def colour_or(rgba: Sequence[float] | None, default: RGBA) -> RGBA:
    """The caller's colour override, or the part's own colour."""
    return default if rgba is None else (rgba[0], rgba[1], rgba[2], rgba[3])


def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of a rotation by ``yaw`` about z."""
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def add_root(spec: mujoco.MjSpec, name: str, pos: Sequence[float], yaw: float, *, movable: bool) -> mujoco.MjsBody:
    """The part's root body: bottom centre at ``pos``; a free joint for objects, a mocap body for fixtures."""
    body = spec.worldbody.add_body(name=name, pos=list(pos), quat=list(yaw_quat(yaw)), mocap=not movable)
    if movable:
        body.add_freejoint(name=f"{name}_joint")
    return body


def _geom(
    body: mujoco.MjsBody,
    kind: mujoco.mjtGeom,
    size: Sequence[float],
    pos: Sequence[float],
    rgba: RGBA,
    quat: Sequence[float],
) -> mujoco.MjsGeom:
    return body.add_geom(
        type=kind,
        size=list(size),
        pos=list(pos),
        quat=list(quat),
        rgba=list(rgba),
        friction=list(FRICTION),
        condim=CONDIM,
    )


def box(
    body: mujoco.MjsBody,
    half: Sequence[float],
    pos: Sequence[float],
    rgba: RGBA,
    quat: Sequence[float] = _AXIS_QUAT["z"],
) -> mujoco.MjsGeom:
    """A box with half extents ``half`` centred at ``pos`` (body frame)."""
    return _geom(body, _BOX, half, pos, rgba, quat)


def cylinder(
    body: mujoco.MjsBody, radius: float, z0: float, z1: float, rgba: RGBA, xy: Sequence[float] = (0.0, 0.0)
) -> mujoco.MjsGeom:
    """An upright cylinder spanning heights ``z0``..``z1`` at ``xy``."""
    return _geom(body, _CYLINDER, (radius, (z1 - z0) / 2), (xy[0], xy[1], (z0 + z1) / 2), rgba, _AXIS_QUAT["z"])


def capsule(
    body: mujoco.MjsBody, radius: float, half_length: float, pos: Sequence[float], axis: str, rgba: RGBA
) -> mujoco.MjsGeom:
    """A capsule (a bar with round ends) along the body's ``axis`` ("x", "y" or "z"), centred at ``pos``."""
    return _geom(body, _CAPSULE, (radius, half_length), pos, rgba, _AXIS_QUAT[axis])


def geom_volume(geom: mujoco.MjsGeom) -> float:
    """Volume of a box, cylinder or capsule geom (the only kinds the builders use)."""
    size = geom.size
    if geom.type == _BOX:
        return 8.0 * size[0] * size[1] * size[2]
    if geom.type == _CYLINDER:
        return math.pi * size[0] ** 2 * 2.0 * size[1]
    if geom.type == _CAPSULE:
        return math.pi * size[0] ** 2 * 2.0 * size[1] + 4.0 / 3.0 * math.pi * size[0] ** 3
    raise ValueError(f"no volume formula for geom type {geom.type}")


def collision_only(geom: mujoco.MjsGeom) -> mujoco.MjsGeom:
    """``geom`` made invisible and put in group 3, which renders and ``reel view`` hide (MuJoCo's convention for
    a collision shape beside drawn ones)."""
    geom.rgba, geom.group = list(SITE_RGBA), SITE_GROUP
    return geom


def drawn_only(geoms: list[mujoco.MjsGeom]) -> list[mujoco.MjsGeom]:
    """``geoms`` that are seen but neither collide nor weigh anything (a collision shape stands in for them)."""
    for geom in geoms:
        geom.contype = geom.conaffinity = 0
        geom.mass = 0.0
    return geoms


def distribute_mass(geoms: Iterable[mujoco.MjsGeom], mass: float) -> None:
    """Give ``geoms`` a total of ``mass`` kg, split in proportion to their volumes (uniform density)."""
    geoms = list(geoms)
    volumes = [geom_volume(g) for g in geoms]
    total = sum(volumes)
    for geom, volume in zip(geoms, volumes, strict=True):
        geom.mass = mass * volume / total


def region_site(body: mujoco.MjsBody, site_name: str, half: Sequence[float], pos: Sequence[float]) -> str:
    """An invisible box site bounding a region (half extents ``half``, centred at ``pos``); returns its name."""
    body.add_site(name=site_name, type=_BOX, size=list(half), pos=list(pos), group=SITE_GROUP, rgba=list(SITE_RGBA))
    return site_name


def point_site(body: mujoco.MjsBody, site_name: str, pos: Sequence[float]) -> str:
    """An invisible marker site (a grasp point, a handle's centre); returns its name."""
    body.add_site(name=site_name, pos=list(pos), size=[0.005, 0.005, 0.005], group=SITE_GROUP, rgba=list(SITE_RGBA))
    return site_name


def top_site(
    body: mujoco.MjsBody,
    site_name: str,
    half_xy: Sequence[float],
    support_z: float,
    rim_z: float | None = None,
    centre_xy: Sequence[float] = (0.0, 0.0),
) -> str:
    """A region box over a support surface at ``support_z`` (up to ``rim_z`` for containers).

    The box reaches ``TOP_BELOW`` under the surface and ``TOP_ABOVE`` over the surface (or
    the rim), so the bottom centre of anything resting there is inside it.
    """
    z0 = support_z - TOP_BELOW
    z1 = max(support_z, rim_z if rim_z is not None else support_z) + TOP_ABOVE
    half = (half_xy[0], half_xy[1], (z1 - z0) / 2)
    return region_site(body, site_name, half, (centre_xy[0], centre_xy[1], (z0 + z1) / 2))


@dataclass(frozen=True)
class GraspHint:
    """Where a top-down grasp centres, how wide the gripped faces are, and the gripper yaw (part frame)."""

    pos: Vec3
    width: float
    yaw: float


def grasp_hint(body: mujoco.MjsBody, name: str, hint: GraspHint) -> tuple[dict[str, str], dict[str, float]]:
    """Add the ``<name>_grasp`` site; return the Part's ``grasp_sites`` and ``extra`` entries for it."""
    if hint.width > 0.07:
        raise ValueError(f"{name}: grasp width {hint.width:.3f} m does not fit the Panda's 8 cm opening")
    site = point_site(body, f"{name}_grasp", hint.pos)
    return {"grasp": site}, {"grasp_width": hint.width, "grasp_yaw": hint.yaw}


def top_down_height(grip_bottom: float, grip_top: float, overall_top: float) -> float:
    """Height of the pads' centre for a top-down grasp on a section spanning ``grip_bottom``..``grip_top``.

    As low as the hand allows (it must stay above ``overall_top``, the part's highest
    point) but no lower than the section's middle, clear of a ledge under the section,
    and never with the pads above its top edge.
    """
    low = grip_bottom + PAD_HALF + PAD_MARGIN
    return min(grip_top - PAD_HALF, max(overall_top - FINGER_REACH, (grip_bottom + grip_top) / 2, low))


def reachable(grip_bottom: float, grip_top: float, overall_top: float) -> bool:
    """Whether the pads fit on that section with the hand clear of the part's top."""
    high = grip_top - PAD_HALF
    return overall_top - FINGER_REACH <= high and grip_bottom + PAD_HALF + PAD_MARGIN <= high


@dataclass(frozen=True)
class Container:
    """An open-topped container: a floor and walls.

    Rectangular containers have outer half extents ``half_x`` x ``half_y``; round ones
    (``segments`` > 0) are a regular polygon of wall boxes whose flat outer faces are
    ``half_x`` from the axis (``half_y`` is ignored), so the distance across two
    opposite walls is exactly ``2 * half_x`` and one wall faces each of +x, -x, +y, -y
    when ``segments`` is a multiple of 4.
    """

    half_x: float
    half_y: float
    height: float  # floor bottom to rim
    wall: float  # wall thickness
    floor: float  # floor thickness
    segments: int = 0  # 0: rectangular; otherwise the number of wall boxes around a round container

    @property
    def is_round(self) -> bool:
        return self.segments > 0

    @property
    def inner_half(self) -> tuple[float, float]:
        """Half extents of the inside (for a round container: of the square inscribed in its inner circle)."""
        if self.is_round:
            r = (self.half_x - self.wall) * math.sqrt(0.5)
            return (r, r)
        return (self.half_x - self.wall, self.half_y - self.wall)

    @property
    def outer_radius(self) -> float:
        """Radius of the disc the container's footprint fits in."""
        if self.is_round:
            return self.half_x / math.cos(math.pi / self.segments)
        return math.hypot(self.half_x, self.half_y)

    def inner_region(self) -> tuple[Vec3, Vec3]:
        """(half extents, centre) of the box inside the container, from its bottom (through the floor) to the rim."""
        hx, hy = self.inner_half
        return (hx, hy, self.height / 2), (0.0, 0.0, self.height / 2)


def add_container(
    body: mujoco.MjsBody, c: Container, rgba: RGBA, origin: Sequence[float] = (0.0, 0.0, 0.0)
) -> list[mujoco.MjsGeom]:
    """Add a container's floor and walls to ``body`` with the floor's bottom centre at ``origin``."""
    ox, oy, oz = origin
    wall_half_z = (c.height - c.floor) / 2
    wall_z = oz + c.floor + wall_half_z
    if c.is_round:
        geoms = [cylinder(body, c.half_x, oz, oz + c.floor, rgba, (ox, oy))]
        half_len = c.half_x * math.tan(math.pi / c.segments)
        r_mid = c.half_x - c.wall / 2
        for i in range(c.segments):
            a = 2 * math.pi * i / c.segments
            pos = (ox + r_mid * math.cos(a), oy + r_mid * math.sin(a), wall_z)
            geoms.append(box(body, (c.wall / 2, half_len, wall_half_z), pos, rgba, yaw_quat(a)))
        return geoms
    geoms = [box(body, (c.half_x, c.half_y, c.floor / 2), (ox, oy, oz + c.floor / 2), rgba)]
    for sign in (-1.0, 1.0):
        geoms.append(
            box(body, (c.wall / 2, c.half_y, wall_half_z), (ox + sign * (c.half_x - c.wall / 2), oy, wall_z), rgba)
        )
        geoms.append(
            box(
                body,
                (c.half_x - c.wall, c.wall / 2, wall_half_z),
                (ox, oy + sign * (c.half_y - c.wall / 2), wall_z),
                rgba,
            )
        )
    return geoms


def rim_grasp(c: Container, y: float = 0.0) -> GraspHint:
    """A top-down grasp on the container's +x wall at the rim (at ``y``), fingers closing across the wall (along x).

    The pads centre just under the rim, but high enough for the inner finger to clear the floor.
    """
    z = max(c.height - PAD_DEPTH, c.floor + PAD_HALF + PAD_MARGIN)
    return GraspHint((c.half_x - c.wall / 2, y, z), c.wall, math.pi / 2)


def add_divider(
    body: mujoco.MjsBody, c: Container, along: str, at: float, span: tuple[float, float], rgba: RGBA
) -> mujoco.MjsGeom:
    """A wall inside a rectangular container from its floor to its rim.

    ``along="x"``: a wall parallel to x at y = ``at`` covering x in ``span``;
    ``along="y"``: parallel to y at x = ``at`` covering y in ``span``.
    """
    half_z = (c.height - c.floor) / 2
    mid, half_len = (span[0] + span[1]) / 2, (span[1] - span[0]) / 2
    if along == "x":
        return box(body, (half_len, c.wall / 2, half_z), (mid, at, c.floor + half_z), rgba)
    return box(body, (c.wall / 2, half_len, half_z), (at, mid, c.floor + half_z), rgba)


def compartment_site(
    body: mujoco.MjsBody, site_name: str, c: Container, xs: tuple[float, float], ys: tuple[float, float]
) -> str:
    """A region box over ``xs`` x ``ys`` inside container ``c``, from its bottom (through the floor) to its rim."""
    half = ((xs[1] - xs[0]) / 2, (ys[1] - ys[0]) / 2, c.height / 2)
    return region_site(body, site_name, half, ((xs[0] + xs[1]) / 2, (ys[0] + ys[1]) / 2, c.height / 2))


@dataclass(frozen=True)
class Shelving:
    """A carcass: horizontal boards between two side panels, optionally a back panel, open at the front (+x).

    Cabinets, shelves, wine racks and the microwave's box are all one of these; bay ``i``
    is the space between board ``i`` and board ``i + 1``.
    """

    half_x: float  # half the depth
    half_y: float  # half the width
    board_z: tuple[float, ...]  # bottom height of each board, lowest first
    thickness: float
    back: bool = True

    @property
    def height(self) -> float:
        return self.board_z[-1] + self.thickness

    @property
    def back_x(self) -> float:
        """x of the inside face of the back panel (or of the open back)."""
        return -self.half_x + (self.thickness if self.back else 0.0)

    def bay(self, i: int) -> tuple[float, float]:
        """(bottom, top) heights of the free space in bay ``i``."""
        return self.board_z[i] + self.thickness, self.board_z[i + 1]

    def bay_region(self, i: int) -> tuple[Vec3, Vec3]:
        """(half extents, centre) of the box filling bay ``i``, reaching down through the board it rests on."""
        z0, z1 = self.board_z[i], self.board_z[i + 1]
        hx = (self.half_x - self.back_x) / 2
        return (hx, self.half_y - self.thickness, (z1 - z0) / 2), (self.half_x - hx, 0.0, (z0 + z1) / 2)


def add_shelving(body: mujoco.MjsBody, s: Shelving, rgba: RGBA) -> list[mujoco.MjsGeom]:
    """Add the carcass's boards, side panels and back to ``body`` (bottom centre at the body origin)."""
    t, h = s.thickness, s.height
    geoms = [box(body, (s.half_x, s.half_y - t, t / 2), (0.0, 0.0, z + t / 2), rgba) for z in s.board_z]
    for sign in (-1.0, 1.0):
        geoms.append(box(body, (s.half_x, t / 2, h / 2), (0.0, sign * (s.half_y - t / 2), h / 2), rgba))
    if s.back:
        geoms.append(box(body, (t / 2, s.half_y - t, h / 2), (-s.half_x + t / 2, 0.0, h / 2), rgba))
    return geoms
