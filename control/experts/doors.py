"""Hinged doors (a microwave's): pull one open by its handle around the hinge, or push it shut by its face.

A point on a door moves along the door's normal as the door turns, so both skills step the
hand along the arc: each step aims at where the handle (or the pushed point of the face)
will be once the door has turned a little further about its hinge, the hand turning with
it. The hand points down, its fingers closing round the top of the vertical handle bar.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ...schemas.command import Command
from ..world.parts import Articulation
from .context import SkillContext, SkillFailed, preshape
from .drawers import BAR_GRASP_ROOM, over_to
from .motion import yaw_matrix

#: Radians a door turns per step the hand aims ahead, and steps a swing may take.
TURN_LEAD, SWING_STEPS = 0.12, 160
#: How far past the threshold to take the door (rad), so it stays Open / Closed once let go.
OVERSHOOT_OPEN, OVERSHOOT_CLOSE = 0.2, 0.03
#: A swing has stalled when the door turned less than ``STALL_TURN`` (rad) over the last ``STALL_STEPS`` steps.
STALL_STEPS, STALL_TURN = 15, 0.01
#: Grasp-and-swing tries before giving up.
ATTEMPTS = 3
#: The hand has lost the handle it pulls when the TCP is this far from it (m).
SLIPPED = 0.03
#: How far in front of the handle (m) the hand comes to before it closes in, and backs off to after.
STANDOFF = 0.08
#: How far inboard of the handle (m), toward the hinge, the closed fingertips push a door's face.
PUSH_INBOARD = 0.05
#: How far above the handle bar's centre (m) the fingers take it: near its top, from above.
GRASP_ABOVE = 0.03
#: How far the closed fingertips reach ahead of the TCP (m).
FINGERTIP_REACH = 0.01


def swing(ctx: SkillContext, art: Articulation, opening: bool) -> Iterator[Command]:
    """Open a door by pulling its handle round the hinge, or close it by pushing its face."""
    jid, adr = ctx.joint(art)
    end = float(ctx.m.jnt_range[jid][1])
    goal = min(art.open_at + OVERSHOOT_OPEN, end) if opening else art.closed_at - OVERSHOOT_CLOSE
    turning = 1.0 if opening else -1.0  # the joint's direction
    about_z = float(ctx.d.xaxis[jid][2])  # +1 or -1: the joint's positive direction about world +z
    hinge = ctx.world_to_base(ctx.d.xanchor[jid].copy())

    def normal() -> np.ndarray:
        """The door's outward normal now (horizontal, base frame): from the door's plane toward its handle."""
        door = ctx.m.jnt_bodyid[jid]
        out = ctx.d.xmat[door].reshape(3, 3)[:, 0].copy()
        out[2] = 0.0
        return out / np.linalg.norm(out)

    def point(mode: str) -> np.ndarray:
        """Where the hand works: the handle's top ("pull"), or a point of the door's outer face inboard of the
        handle ("push" shut)."""
        handle = ctx.world_to_base(ctx.site_pos(art.handle_site)) + np.array([0.0, 0.0, GRASP_ABOVE])
        if mode == "pull":
            return handle
        n = normal()
        radial = handle - hinge
        radial -= (radial @ n) * n
        radial[2] = 0.0
        face = handle - n * (art.handle_standoff - FINGERTIP_REACH)
        return face - radial / float(np.linalg.norm(radial)) * PUSH_INBOARD

    def ahead(p: np.ndarray) -> np.ndarray:
        """``p`` turned ``TURN_LEAD`` further about the hinge, the way the door is to go."""
        turn = yaw_matrix(turning * about_z * TURN_LEAD)
        return hinge + turn @ (p - hinge)

    def pose() -> np.ndarray:
        """Pointing down, the fingers (and the hand's length) along the door: the arm keeps its usual posture
        above the table, where a hand pointing at a low door brought the forearm down onto the table."""
        tangent = np.cross(np.array([0.0, 0.0, 1.0]), normal())
        return ctx.mover.orientation(ctx.gripper_yaw_for_finger_axis(tangent))

    modes = ["pull" if opening else "push"] * ATTEMPTS
    for mode in modes:
        yield from ctx.mover.grip(preshape(2 * 0.01 + BAR_GRASP_ROOM) if mode == "pull" else 1.0, 2)
        yield from over_to(ctx, point(mode) + normal() * STANDOFF, pose())
        yield from ctx.mover.to_pose(point(mode), pose(), speed=0.012, max_steps=60, tolerance=0.005)
        if mode == "pull":
            yield from ctx.mover.grip(1.0)
        history: list[float] = []
        for _ in range(SWING_STEPS):
            q = float(ctx.d.qpos[adr])
            history.append(q)
            if turning * (goal - q) <= 0.0:
                break
            if len(history) > STALL_STEPS and turning * (q - history[-STALL_STEPS]) < STALL_TURN:
                break  # the arm is at its reach, or the door against something: try the next way
            if mode == "pull" and float(np.linalg.norm(ctx.env.tcp_pose()[:3, 3] - point(mode))) > SLIPPED:
                break
            target = ahead(point(mode))
            yield from ctx.mover.to_pose(target, yaw_matrix(turning * about_z * TURN_LEAD) @ pose(), max_steps=1)
        if mode == "pull":
            yield from ctx.mover.grip(-1.0)
        yield from ctx.mover.to_pose(ctx.env.tcp_pose()[:3, 3] + normal() * STANDOFF, pose(), tolerance=0.015)
        reached = float(ctx.d.qpos[adr])
        if (opening and reached >= art.open_at) or (not opening and reached <= art.closed_at):
            return
    raise SkillFailed(
        f"{art.joint} at {reached:.2f} rad, not {'open' if opening else 'closed'} after {len(modes)} tries"
    )
