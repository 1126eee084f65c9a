"""Drawers: pull one open by its handle, or push it shut."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ...schemas.command import Command
from ..world.fixtures import BAR_RADIUS, BAR_STANDOFF
from ..world.parts import Articulation
from .context import SkillContext, SkillFailed, horizontal_grasp

#: Approach-and-slide tries before giving up: a grasp that slips off the bar is retried from a fresh approach.
ATTEMPTS = 3
#: The hand has lost the bar it pulls when the TCP is this far from the handle's centre (m).
SLIPPED = 0.025
#: How far past the threshold to take the drawer (m), so it stays Open / Closed once released.
OVERSHOOT_OPEN, OVERSHOOT_CLOSE = 0.04, 0.008
#: Policy steps a pull or push may take: the servoed hand covers about half a centimetre per step, less at full reach.
PULL_STEPS = 100
#: How far the hand rises after letting go of the drawer (m).
RISE_AFTER = 0.08
#: Opened wide, a drawer stops this far short of its end stop (m).
WIDE_SHORT_OF_STOP = 0.005
#: How far the closed fingertips reach ahead of the TCP, and half their stacked height (m).
FINGERTIP_REACH, FINGERTIP_HALF = 0.0095, 0.015
#: Pushing, the fingertips pass under the bar with this much clearance and press the drawer's front.
PUSH_CLEARANCE = 0.008


def pull_open(ctx: SkillContext, art: Articulation, opening: bool, *, wide: bool = False) -> Iterator[Command]:
    """Drawers: grasp the handle from the front and pull it out, or push it in with closed fingers.

    The handle is a horizontal bar on the drawer's front; the hand points into the
    cabinet with the fingers closing vertically across the bar (see ``world.fixtures``).
    Each step aims a little ahead of where the handle is now (not of where the TCP is),
    so the hand stays centred on the bar instead of drifting off it as the arm sags.
    A push presses the closed fingertips on the drawer's front just under the bar, not
    on the round bar itself: there the arm's sag wedges the fingers under the bar, and
    pressing up against it they drag the drawer out again on the way back. Under the
    bar, a sag only takes them further from it; they stay closed until the hand has
    backed away, since an opened upper finger could hook the bar.

    ``wide`` pulls the drawer out as far as it goes, for something to be put in it: only
    the part outside the cabinet can be reached from above.
    """
    jid, adr = ctx.joint(art)
    out = ctx.drawer_out(art)
    rot = horizontal_grasp(-out)
    direction = 1.0 if opening else -1.0
    if opening:
        goal = float(ctx.m.jnt_range[jid][1]) - WIDE_SHORT_OF_STOP if wide else art.open_at + OVERSHOOT_OPEN
    else:
        goal = art.closed_at - OVERSHOOT_CLOSE
    threshold = art.open_at if opening else art.closed_at
    if opening:
        contact = np.zeros(3)  # the TCP on the bar's centre
    else:  # the fingertips on the drawer's front, under the bar
        contact = -out * (BAR_STANDOFF - FINGERTIP_REACH)
        contact[2] = -(BAR_RADIUS + FINGERTIP_HALF + PUSH_CLEARANCE)
    grip = 1.0 if opening else -1.0  # what the fingers do at the bar: close on it, or stay closed

    def remaining(target: float) -> float:
        """How far (m) the drawer still has to go to ``target``, positive along ``direction``."""
        return direction * (target - float(ctx.d.qpos[adr]))

    def handle() -> np.ndarray:
        return ctx.world_to_base(ctx.site_pos(art.handle_site))

    def slipped() -> bool:
        return opening and float(np.linalg.norm(ctx.env.tcp_pose()[:3, 3] - handle())) > SLIPPED

    for _ in range(ATTEMPTS):
        standoff = float(ctx.rng.uniform(0.07, 0.09))
        yield from ctx.mover.grip(-grip, 2)
        yield from ctx.mover.to_pose(handle() + contact + out * standoff, rot, tolerance=0.008)
        yield from ctx.mover.to_pose(handle() + contact, rot, speed=0.012, max_steps=50, tolerance=0.004)
        if opening:
            yield from ctx.mover.grip(1.0)
        for _ in range(PULL_STEPS):
            if remaining(goal) <= 0.0 or slipped():
                break
            step = direction * min(remaining(goal), 0.02)
            yield from ctx.mover.to_pose(handle() + contact + out * step, rot, max_steps=1, speed=0.025)
        if opening:
            yield from ctx.mover.grip(-1.0)
        yield from ctx.mover.to_pose(ctx.env.tcp_pose()[:3, 3] + out * 0.08, rot, tolerance=0.015)
        # Up, still pointing into the cabinet: the next skill turns the hand to point down, and a hand turning
        # at drawer height sweeps its fingers into the drawer's front and pushes it back in.
        yield from ctx.mover.to_pose(ctx.env.tcp_pose()[:3, 3] + np.array([0.0, 0.0, RISE_AFTER]), rot, tolerance=0.015)
        if remaining(threshold) <= 0.0:
            yield from ctx.mover.grip(-1.0, 2)
            return
    raise SkillFailed(f"{art.joint} stuck at {float(ctx.d.qpos[adr]):.3f} after {ATTEMPTS} tries")
