"""Drawers: pull one open by its handle, or push it shut."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ..controller import Command
from ..world.parts import Articulation
from .context import SkillContext, horizontal_grasp


def pull_open(ctx: SkillContext, art: Articulation, opening: bool) -> Iterator[Command]:
    """Drawers: grasp the handle from the front and pull it out, or push it in with closed fingers.

    The handle is a horizontal bar on the drawer's front; the hand points into the
    cabinet with the fingers closing vertically across the bar (see ``world.fixtures``).
    """
    jid, adr = ctx.joint(art)
    out = ctx.d.xaxis[jid].copy()  # the drawer slides out along this (world) axis
    out[2] = 0.0
    out /= np.linalg.norm(out)
    rot = horizontal_grasp(-out)
    handle = ctx.world_to_base(ctx.site_pos(art.handle_site))
    goal = art.open_at + 0.04 if opening else art.closed_at - 0.008
    standoff = float(ctx.rng.uniform(0.07, 0.09))
    yield from ctx.mover.grip(-1.0 if opening else 1.0, 2)
    yield from ctx.mover.to_pose(handle + out * standoff, rot, tolerance=0.008)
    contact = handle + out * (0.0 if opening else 0.012)
    yield from ctx.mover.to_pose(contact, rot, speed=0.012, max_steps=50, tolerance=0.004)
    if opening:
        yield from ctx.mover.grip(1.0)
    for _ in range(60):
        q = float(ctx.d.qpos[adr])
        if (opening and q >= goal) or (not opening and q <= goal):
            break
        step = float(np.clip(goal - q, -0.02, 0.02)) + (0.0 if opening else -0.01)
        yield from ctx.mover.to_pose(ctx.env.tcp_pose()[:3, 3] + out * step, rot, max_steps=1, speed=0.025)
    yield from ctx.mover.grip(-1.0)
    yield from ctx.mover.to_pose(ctx.env.tcp_pose()[:3, 3] + out * 0.08, rot, tolerance=0.015)
