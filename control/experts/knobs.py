"""Knobs with a lever (a stove's): push the lever's tip around the knob's axis."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ...schemas.command import Command
from ..world.parts import Articulation
from .context import SkillContext, raised


def turn(ctx: SkillContext, art: Articulation, on: bool) -> Iterator[Command]:
    """Knobs with a lever: push the lever's tip around the knob's axis with the closed fingers."""
    jid, adr = ctx.joint(art)
    pivot = ctx.world_to_base(ctx.d.xanchor[jid].copy())
    tip = ctx.world_to_base(ctx.site_pos(art.handle_site))
    radius_vec = tip - pivot
    radius_vec[2] = 0.0
    radius = float(np.linalg.norm(radius_vec))
    start = float(np.arctan2(radius_vec[1], radius_vec[0]))
    sign = 1.0 if on else -1.0  # increasing joint angle turns it on
    geometric = sign * (1.0 if ctx.d.xaxis[jid][2] >= 0 else -1.0)  # which way that is about +z
    target = (art.open_at + 0.25) if on else (art.closed_at - 0.15)
    sweep = target - float(ctx.d.qpos[adr])
    yaw = ctx.gripper_yaw_for_finger_axis(_finger_axis(ctx, art, tip, start))
    height = tip[2]
    behind = start - geometric * 0.45  # start the push from behind the lever
    approach = pivot + radius * np.array([np.cos(behind), np.sin(behind), 0.0])
    approach[2] = height
    yield from ctx.mover.grip(1.0, 3)
    yield from ctx.mover.to(raised(approach, 0.08), yaw, tolerance=0.01)
    yield from ctx.mover.to(approach, yaw, speed=0.012)
    angles = np.linspace(behind, start + geometric * (abs(sweep) + 0.1), 24)
    for angle in angles:
        point = pivot + radius * np.array([np.cos(angle), np.sin(angle), 0.0])
        point[2] = height
        yield from ctx.mover.to(point, yaw, max_steps=2, speed=0.02)
        q = float(ctx.d.qpos[adr])
        if (on and q >= target) or (not on and q <= target):
            break
    yield from ctx.mover.to(raised(ctx.env.tcp_pose()[:3, 3], 0.08), yaw, tolerance=0.02)


#: Half the Panda hand's length along its finger axis (m): it reaches this far either side of the TCP.
HAND_HALF_LENGTH = 0.11


def _finger_axis(ctx: SkillContext, art: Articulation, tip: np.ndarray, start: float) -> np.ndarray:
    """The fingers close along the lever (radial) unless the hand, 22 cm long that way, would then reach into a
    neighbouring part (a basket beside the stove); then across it."""
    radial = np.array([np.cos(start), np.sin(start), 0.0])
    tangential = np.array([-np.sin(start), np.cos(start), 0.0])
    stove = next(p for p in ctx.env.scene.parts.values() if art in p.articulations.values())
    tip_world = tip + ctx.base
    along, across = (ctx.axis_clearance(tip_world, a, HAND_HALF_LENGTH, (stove,)) for a in (radial, tangential))
    return radial if along >= 0.0 or along >= across else tangential
