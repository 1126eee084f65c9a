"""Pick-and-place: grasp an object from above at its grasp hint, carry it, set it down on or in a place."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ..controller import Command
from ..tasks.predicates import Area, Site
from ..world.geometry import TOP_BELOW
from ..world.parts import Part
from .context import SkillContext, SkillFailed, raised, yaw_of

APPROACH = 0.12  # m above a grasp or place point
LIFT = 0.16  # m above the table top when carrying
PLACE_CLEARANCE = 0.015  # m between an object's bottom and the surface when it is let go


class PickPlace:
    def __init__(self, ctx: SkillContext) -> None:
        self.ctx = ctx
        self.held_offset = 0.0

    def pick(self, part: Part) -> Iterator[Command]:
        site = part.grasp_sites["grasp"]
        body = self.ctx.body_id(part)
        rot = self.ctx.d.xmat[body].reshape(3, 3)
        gy = part.extra.get("grasp_yaw", 0.0) + float(self.ctx.rng.uniform(-0.12, 0.12))
        finger_axis = rot @ np.array([-np.sin(gy), np.cos(gy), 0.0])
        yaw = self.ctx.gripper_yaw_for_finger_axis(finger_axis)
        along = rot @ np.array([np.cos(gy), np.sin(gy), 0.0])  # across the fingers: a small offset is harmless
        grasp = self.ctx.world_to_base(self.ctx.site_pos(site)) + along * float(self.ctx.rng.uniform(-0.006, 0.006))
        grasp[2] += float(self.ctx.rng.uniform(-0.004, 0.002))
        self.held_offset = float(self.ctx.d.site(site).xpos[2] - self.ctx.d.xpos[body][2])
        yield from self.ctx.mover.grip(-1.0, 2)
        yield from self.ctx.mover.to(raised(grasp, APPROACH), yaw, tolerance=0.01)
        yield from self.ctx.mover.to(grasp, yaw, speed=0.015, max_steps=60)
        yield from self.ctx.mover.grip(1.0)
        lift = grasp.copy()
        lift[2] = max(grasp[2] + 0.1, LIFT)
        yield from self.ctx.mover.to(lift, yaw, tolerance=0.015, speed=0.02)
        if self.ctx.d.xpos[body][2] < self.ctx.base[2] + 0.03 and not self._held(part):
            raise SkillFailed(f"{part.name} was not lifted")

    def _held(self, part: Part) -> bool:
        body = self.ctx.body_id(part)
        return bool(self.ctx.d.xpos[body][2] - self.ctx.base[2] > 0.03)

    def place(self, part: Part, place: Site | Area, inside: bool) -> Iterator[Command]:
        target = self._place_point(place, inside)
        yaw = yaw_of(self.ctx.env.tcp_pose()[:3, :3] @ self.ctx.mover.down.T)
        drop = self.ctx.world_to_base(target) + np.array([0.0, 0.0, self.held_offset + PLACE_CLEARANCE])
        drop[:2] += self.ctx.rng.uniform(-0.008, 0.008, 2)
        above = drop.copy()
        above[2] = max(drop[2] + APPROACH * 0.8, LIFT)
        yield from self.ctx.mover.to(above, yaw, tolerance=0.012)
        yield from self.ctx.mover.to(drop, yaw, speed=0.015, max_steps=60)
        yield from self.ctx.mover.grip(-1.0)
        yield from self.ctx.mover.to(raised(drop, 0.1), yaw, tolerance=0.02)

    def _place_point(self, place: Site | Area, inside: bool) -> np.ndarray:
        """World point where the held object's bottom should come to rest."""
        if isinstance(place, Area):
            site = place.support_site
            x0, y0, x1, y1 = place.boxes[0]
            local = np.array([(x0 + x1) / 2, (y0 + y1) / 2, TOP_BELOW - self.ctx.m.site_size[site][2]])
        else:
            site = place.id
            half = self.ctx.m.site_size[site]
            is_top = any(p.top_site == self.ctx.m.site(site).name for p in self.ctx.env.scene.parts.values())
            local = np.array([0.0, 0.0, -half[2] + (TOP_BELOW if is_top else 0.01)])
        return self.ctx.d.site_xpos[site] + self.ctx.d.site_xmat[site].reshape(3, 3) @ local
