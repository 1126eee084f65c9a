"""Drawers: pull one open by its handle, or push it shut."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ...schemas.command import Command
from ..world.fixtures import BAR_RADIUS
from ..world.parts import Articulation
from .context import FINGERS_BELOW_TCP, HAND_RADIUS, SkillContext, SkillFailed, horizontal_grasp, preshape

#: Approach-and-slide tries before giving up: a grasp that slips off the bar is retried from a fresh approach.
ATTEMPTS = 3
#: The hand has lost the bar it pulls when the TCP is this far from the handle's centre (m).
SLIPPED = 0.025
#: How far past the threshold to take the drawer (m), so it stays Open / Closed once released.
OVERSHOOT_OPEN, OVERSHOOT_CLOSE = 0.04, 0.008
#: Policy steps a pull or push may take: the servoed hand covers about half a centimetre per step, less at full reach.
PULL_STEPS = 100
#: How far ahead of the handle each pull or push aims (m): the servos follow with a force that grows with it.
PULL_LEAD = 0.04
#: Half the hand's extent along its fingers' axis (m), how far in front of a handle it reaches to (m), the room it
#: keeps above what is under it (m), and how far (rad) it may roll its fingers off vertical and still pinch the bar.
HAND_HALF, HAND_AHEAD, ROLL_MARGIN, MAX_ROLL = 0.105, 0.12, 0.01, 1.2
#: Opening round a handle bar beyond its thickness (m), before the preshape's own margin.
BAR_GRASP_ROOM = 0.01
#: How far the hand rises after letting go of the drawer (m).
RISE_AFTER = 0.08
#: Opened wide, a drawer stops this far short of its end stop (m); within ``WIDE_ENOUGH`` of it, it is wide open.
WIDE_SHORT_OF_STOP, WIDE_ENOUGH = 0.005, 0.03
#: How far the closed fingertips reach ahead of the TCP, and half their stacked height (m).
FINGERTIP_REACH, FINGERTIP_HALF = 0.0095, 0.015
#: Pushing, the fingertips pass under the bar with this much clearance and press the drawer's front.
PUSH_CLEARANCE = 0.008


def _roll(ctx: SkillContext, art: Articulation, out: np.ndarray) -> float:
    """How far (rad) to roll the hand off vertical at a handle: upright it reaches ``HAND_HALF`` below the bar, and a
    low handle (LIBERO's cabinet is 22 cm tall), or a plate in front of the drawer, leaves less room than that."""
    bar = ctx.site_pos(art.handle_site)
    ahead = bar + out * HAND_AHEAD
    cabinet = ctx.m.body_rootid[ctx.m.joint(art.joint).bodyid]
    under = [p for p in ctx.standing() if ctx.body_id(p) != cabinet and ctx.gap_to(p, ahead) < HAND_AHEAD]
    floor = max([ctx.base[2]] + [float(ctx.d.xpos[ctx.body_id(p)][2]) + p.height for p in under])
    room = float(bar[2]) - floor - ROLL_MARGIN
    return float(np.arccos(np.clip(room / HAND_HALF, np.cos(MAX_ROLL), 1.0)))


def over_to(ctx: SkillContext, point: np.ndarray, rot: np.ndarray) -> Iterator[Command]:
    """To ``point`` (base frame) in front of a handle, with orientation ``rot``: up over whatever stands between
    (a bottle in the way, knocked over, would lie in front of the drawer), across at that height, then down."""
    tcp = ctx.env.tcp_pose()[:3, 3]
    height = max(float(point[2]), ctx.pass_over(tcp[:2], point[:2], FINGERS_BELOW_TCP, HAND_RADIUS, exclude=()))
    if tcp[2] < height - 0.01:
        yield from ctx.mover.to_pose(np.array([tcp[0], tcp[1], height]), ctx.env.tcp_pose()[:3, :3], tolerance=0.015)
    yield from ctx.mover.to_pose(np.array([point[0], point[1], height]), rot, tolerance=0.015)
    yield from ctx.mover.to_pose(point, rot, tolerance=0.008)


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
    rot = horizontal_grasp(-out, _roll(ctx, art, out))
    direction = 1.0 if opening else -1.0
    if opening:
        end = float(ctx.m.jnt_range[jid][1]) - WIDE_SHORT_OF_STOP  # short of the stop: the drawer would bounce
        goal = end if wide else min(art.open_at + OVERSHOOT_OPEN, end)
    else:
        goal = art.closed_at - OVERSHOOT_CLOSE
    threshold = art.open_at if opening else art.closed_at
    if opening:
        contact = np.zeros(3)  # the TCP on the bar's centre
    else:  # the fingertips on the drawer's front, under the bar
        contact = -out * (art.handle_standoff - FINGERTIP_REACH)
        contact[2] = -(BAR_RADIUS + FINGERTIP_HALF + PUSH_CLEARANCE)
    # Opened just round the bar: fully open, the fingers span 12 cm and catch the bars of the drawers above and
    # below when those are 7.5 cm apart (LIBERO's cabinet).
    around = preshape(2 * BAR_RADIUS + BAR_GRASP_ROOM)

    def remaining(target: float) -> float:
        """How far (m) the drawer still has to go to ``target``, positive along ``direction``."""
        return direction * (target - float(ctx.d.qpos[adr]))

    def handle() -> np.ndarray:
        return ctx.world_to_base(ctx.site_pos(art.handle_site))

    def slipped() -> bool:
        return opening and float(np.linalg.norm(ctx.env.tcp_pose()[:3, 3] - handle())) > SLIPPED

    for _ in range(ATTEMPTS):
        standoff = float(ctx.rng.uniform(0.07, 0.09))
        yield from ctx.mover.grip(around if opening else 1.0, 2)
        yield from over_to(ctx, handle() + contact + out * standoff, rot)
        yield from ctx.mover.to_pose(handle() + contact, rot, speed=0.012, max_steps=50, tolerance=0.004)
        if opening:
            yield from ctx.mover.grip(1.0)
        for _ in range(PULL_STEPS):
            if remaining(goal) <= 0.0 or slipped():
                break
            step = direction * min(remaining(goal), PULL_LEAD)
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
