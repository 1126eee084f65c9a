"""Making room: an object that a drawer, pulled out, would cover is first moved clear of it, and so is
one that stands where the hand must come down for another.

LIBERO's ``open_the_top_drawer_and_put_the_bowl_inside`` stands the bowl a few centimetres in
front of the cabinet: the top drawer, pulled out wide enough to take the bowl, slides over half
of it, and a hand coming down from above meets the drawer. An operator moves the bowl aside
first, then opens the drawer; so does the expert. What the drawer would cover is found by
sliding it out in the model's kinematics only (no simulation step) and casting rays down.
LIBERO-Object's cream cheese fits the fingers across one pair of faces only, and the hand, 21 cm
long that way, may come down on a can beside it: the can is set aside first.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager, nullcontext

import mujoco
import numpy as np

from ..tasks.predicates import Area
from ..world.parts import Articulation, Part
from .context import SkillContext
from .pick_place import HAND_HALF_LENGTH, REACH

#: How far round an object's footprint (m) the hand needs open sky above: its fingers, outside the rim.
HAND_ROOM = 0.04
#: Where a moved object may go: this far from every other part's base (m), within reach less this margin (m).
SPOT_CLEARANCE, REACH_MARGIN = 0.03, 0.06
#: How far (m) a part set aside stays from the base of what the hand then grasps: the hand's half length, and more.
HAND_LENGTH = HAND_HALF_LENGTH + 0.03
#: The spots tried, as distances (m) from where the object stands and directions round it.
SPOT_RADII, SPOT_DIRECTIONS = (0.08, 0.12, 0.16, 0.2, 0.25), 16


@contextmanager
def drawer_out(ctx: SkillContext, art: Articulation) -> Iterator[None]:
    """The model's kinematics with ``art`` pulled out to its end stop, for ray casts; put back on leaving.
    Only positions are recomputed (``mj_kinematics``), and every one of them is again once the joint is back, so
    the simulation goes on exactly as without the look."""
    _, adr = ctx.joint(art)
    was = float(ctx.d.qpos[adr])
    ctx.d.qpos[adr] = float(ctx.m.jnt_range[ctx.m.joint(art.joint).id][1])
    mujoco.mj_kinematics(ctx.m, ctx.d)
    try:
        yield
    finally:
        ctx.d.qpos[adr] = was
        mujoco.mj_kinematics(ctx.m, ctx.d)


def _sky_over(ctx: SkillContext, part: Part, centre: np.ndarray) -> bool:
    """Whether nothing but ``part`` is above its footprint round ``centre`` (world), fingers' room included."""
    radius = part.footprint + HAND_ROOM
    angles = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ring = [centre + radius * np.array([np.cos(a), np.sin(a), 0.0]) for a in angles]
    return all(ctx.open_above(point, part) for point in [centre, *ring])


def covered_when_open(ctx: SkillContext, part: Part, art: Articulation) -> bool:
    """Whether drawer ``art``, pulled out, would be over ``part`` where it stands."""
    centre = ctx.d.xpos[ctx.body_id(part)].copy() + np.array([0.0, 0.0, 0.01])
    with drawer_out(ctx, art):
        return not _sky_over(ctx, part, centre)


def spot_clear_of(
    ctx: SkillContext, part: Part, art: Articulation | None = None, avoid: Part | None = None
) -> Area | None:
    """The nearest spot on ``part``'s support where it is clear of drawer ``art`` pulled out, of the other parts'
    bases and of where the hand comes down for ``avoid``, and within the arm's reach: as an area to set it down in."""
    support = next(p for p in ctx.env.scene.parts.values() if p.category.endswith(("table", "floor")))
    site = ctx.m.site(support.top_site).id
    here = ctx.d.xpos[ctx.body_id(part)].copy() + np.array([0.0, 0.0, 0.01])
    angles = np.linspace(0, 2 * np.pi, SPOT_DIRECTIONS, endpoint=False)
    spots = [here + r * np.array([np.cos(a), np.sin(a), 0.0]) for r in SPOT_RADII for a in angles]
    rot, origin, half = ctx.d.site_xmat[site].reshape(3, 3), ctx.d.site_xpos[site], ctx.m.site_size[site]

    def fits(spot: np.ndarray) -> bool:
        local = rot.T @ (spot - origin)
        return (
            bool(np.all(np.abs(local[:2]) <= half[:2] - part.footprint))
            and float(np.linalg.norm(spot[:2] - ctx.base[:2])) <= REACH - REACH_MARGIN
            and ctx.point_clearance(spot, (part,)) >= part.footprint + SPOT_CLEARANCE
            and _sky_over(ctx, part, spot)
            and (avoid is None or ctx.gap_to(avoid, spot) >= part.footprint + HAND_LENGTH)
        )

    with drawer_out(ctx, art) if art is not None else nullcontext():
        spot = next((s for s in spots if fits(s)), None)
    if spot is None:
        return None
    x, y = (rot.T @ (spot - origin))[:2]
    return Area(site, ((x - 0.005, y - 0.005, x + 0.005, y + 0.005),))
