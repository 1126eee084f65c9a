"""The scripted skills experts are made of: pick-and-place, drawers and doors, knobs.

Each skill is a generator of commands that reads the simulator's ground truth as it
goes (where the grasp site is now, how far the drawer has moved), so it adapts to how
the previous steps actually turned out instead of replaying a fixed trajectory.
Randomised grasp offsets, heights and speeds make every demonstration different.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ..controller import Command
from ..env import PandaEnv
from ..tasks.predicates import Area, Site
from ..world.geometry import TOP_BELOW
from ..world.parts import Articulation, Part
from .motion import Mover, closest_equivalent_yaw

APPROACH = 0.12  # m above a grasp or place point
LIFT = 0.16  # m above the table top when carrying
PLACE_CLEARANCE = 0.015  # m between an object's bottom and the surface when it is let go


class SkillFailed(RuntimeError):
    """A skill could not do its job (e.g. the object slipped); the episode is a failure."""


def raised(point: np.ndarray, dz: float) -> np.ndarray:
    return point + np.array([0.0, 0.0, dz])


def _horizontal_grasp(pointing: np.ndarray) -> np.ndarray:
    """TCP orientation with the hand pointing along horizontal ``pointing`` and the fingers closing vertically."""
    z = pointing / np.linalg.norm(pointing)
    y = np.array([0.0, 0.0, 1.0])
    x = np.cross(y, z)
    return np.column_stack([x, y, z])


def _yaw_of(rot: np.ndarray) -> float:
    return float(np.arctan2(rot[1, 0], rot[0, 0]))


class Skills:
    def __init__(self, env: PandaEnv, mover: Mover, rng: np.random.Generator) -> None:
        self.env = env
        self.m = env.model
        self.d = env.data
        self.mover = mover
        self.rng = rng
        self.base = env.base_pos
        self.finger_yaw0 = float(np.arctan2(mover.down[1, 1], mover.down[0, 1]))  # finger axis at yaw 0

    # --- geometry helpers ------------------------------------------------------------------
    def _world_to_base(self, p: np.ndarray) -> np.ndarray:
        return p - self.base

    def _gripper_yaw_for_finger_axis(self, axis_world: np.ndarray) -> float:
        """The command yaw that makes the fingers close along ``axis_world`` (nearest to the current yaw)."""
        wanted = float(np.arctan2(axis_world[1], axis_world[0])) - self.finger_yaw0
        current = _yaw_of(self.env.tcp_pose()[:3, :3] @ self.mover.down.T)
        return closest_equivalent_yaw(wanted, current)

    def _body_id(self, part: Part) -> int:
        return self.m.body(part.body).id

    def _site_pos(self, name: str) -> np.ndarray:
        return self.d.site(name).xpos.copy()

    # --- pick and place --------------------------------------------------------------------
    def pick(self, part: Part) -> Iterator[Command]:
        site = part.grasp_sites["grasp"]
        body = self._body_id(part)
        rot = self.d.xmat[body].reshape(3, 3)
        gy = part.extra.get("grasp_yaw", 0.0) + float(self.rng.uniform(-0.12, 0.12))
        finger_axis = rot @ np.array([-np.sin(gy), np.cos(gy), 0.0])
        yaw = self._gripper_yaw_for_finger_axis(finger_axis)
        along = rot @ np.array([np.cos(gy), np.sin(gy), 0.0])  # across the fingers: a small offset is harmless
        grasp = self._world_to_base(self._site_pos(site)) + along * float(self.rng.uniform(-0.006, 0.006))
        grasp[2] += float(self.rng.uniform(-0.004, 0.002))
        self.held_offset = float(self.d.site(site).xpos[2] - self.d.xpos[body][2])
        yield from self.mover.grip(-1.0, 2)
        yield from self.mover.to(raised(grasp, APPROACH), yaw, tolerance=0.01)
        yield from self.mover.to(grasp, yaw, speed=0.015, max_steps=60)
        yield from self.mover.grip(1.0)
        lift = grasp.copy()
        lift[2] = max(grasp[2] + 0.1, LIFT)
        yield from self.mover.to(lift, yaw, tolerance=0.015, speed=0.02)
        if self.d.xpos[body][2] < self.base[2] + 0.03 and not self._held(part):
            raise SkillFailed(f"{part.name} was not lifted")

    def _held(self, part: Part) -> bool:
        body = self._body_id(part)
        return bool(self.d.xpos[body][2] - self.base[2] > 0.03)

    def place(self, part: Part, place: Site | Area, inside: bool) -> Iterator[Command]:
        target = self._place_point(place, inside)
        yaw = _yaw_of(self.env.tcp_pose()[:3, :3] @ self.mover.down.T)
        drop = self._world_to_base(target) + np.array([0.0, 0.0, self.held_offset + PLACE_CLEARANCE])
        drop[:2] += self.rng.uniform(-0.008, 0.008, 2)
        above = drop.copy()
        above[2] = max(drop[2] + APPROACH * 0.8, LIFT)
        yield from self.mover.to(above, yaw, tolerance=0.012)
        yield from self.mover.to(drop, yaw, speed=0.015, max_steps=60)
        yield from self.mover.grip(-1.0)
        yield from self.mover.to(raised(drop, 0.1), yaw, tolerance=0.02)

    def _place_point(self, place: Site | Area, inside: bool) -> np.ndarray:
        """World point where the held object's bottom should come to rest."""
        if isinstance(place, Area):
            site = place.support_site
            x0, y0, x1, y1 = place.boxes[0]
            local = np.array([(x0 + x1) / 2, (y0 + y1) / 2, TOP_BELOW - self.m.site_size[site][2]])
        else:
            site = place.id
            half = self.m.site_size[site]
            is_top = any(p.top_site == self.m.site(site).name for p in self.env.scene.parts.values())
            local = np.array([0.0, 0.0, -half[2] + (TOP_BELOW if is_top else 0.01)])
        return self.d.site_xpos[site] + self.d.site_xmat[site].reshape(3, 3) @ local

    # --- articulations ---------------------------------------------------------------------
    def _joint(self, art: Articulation) -> tuple[int, int]:
        joint = self.m.joint(art.joint)
        return joint.id, joint.qposadr[0]

    def pull_open(self, art: Articulation, opening: bool) -> Iterator[Command]:
        """Drawers: grasp the handle from the front and pull it out, or push it in with closed fingers.

        The handle is a horizontal bar on the drawer's front; the hand points into the
        cabinet with the fingers closing vertically across the bar (see ``world.fixtures``).
        """
        jid, adr = self._joint(art)
        out = self.d.xaxis[jid].copy()  # the drawer slides out along this (world) axis
        out[2] = 0.0
        out /= np.linalg.norm(out)
        rot = _horizontal_grasp(-out)
        handle = self._world_to_base(self._site_pos(art.handle_site))
        goal = art.open_at + 0.04 if opening else art.closed_at - 0.008
        standoff = float(self.rng.uniform(0.07, 0.09))
        yield from self.mover.grip(-1.0 if opening else 1.0, 2)
        yield from self.mover.to_pose(handle + out * standoff, rot, tolerance=0.008)
        contact = handle + out * (0.0 if opening else 0.012)
        yield from self.mover.to_pose(contact, rot, speed=0.012, max_steps=50, tolerance=0.004)
        if opening:
            yield from self.mover.grip(1.0)
        for _ in range(60):
            q = float(self.d.qpos[adr])
            if (opening and q >= goal) or (not opening and q <= goal):
                break
            step = float(np.clip(goal - q, -0.02, 0.02)) + (0.0 if opening else -0.01)
            yield from self.mover.to_pose(self.env.tcp_pose()[:3, 3] + out * step, rot, max_steps=1, speed=0.025)
        yield from self.mover.grip(-1.0)
        yield from self.mover.to_pose(self.env.tcp_pose()[:3, 3] + out * 0.08, rot, tolerance=0.015)

    def turn(self, art: Articulation, on: bool) -> Iterator[Command]:
        """Knobs with a lever: push the lever's tip around the knob's axis with the closed fingers."""
        jid, adr = self._joint(art)
        pivot = self._world_to_base(self.d.xanchor[jid].copy())
        tip = self._world_to_base(self._site_pos(art.handle_site))
        radius_vec = tip - pivot
        radius_vec[2] = 0.0
        radius = float(np.linalg.norm(radius_vec))
        start = float(np.arctan2(radius_vec[1], radius_vec[0]))
        sign = 1.0 if on else -1.0  # increasing joint angle turns it on
        geometric = sign * (1.0 if self.d.xaxis[jid][2] >= 0 else -1.0)  # which way that is about +z
        target = (art.open_at + 0.25) if on else (art.closed_at - 0.15)
        sweep = target - float(self.d.qpos[adr])
        yaw = self._gripper_yaw_for_finger_axis(np.array([np.cos(start), np.sin(start), 0.0]))
        height = tip[2]
        behind = start - geometric * 0.45  # start the push from behind the lever
        approach = pivot + radius * np.array([np.cos(behind), np.sin(behind), 0.0])
        approach[2] = height
        yield from self.mover.grip(1.0, 3)
        yield from self.mover.to(raised(approach, 0.08), yaw, tolerance=0.01)
        yield from self.mover.to(approach, yaw, speed=0.012, max_steps=50)
        angles = np.linspace(behind, start + geometric * (abs(sweep) + 0.1), 24)
        for angle in angles:
            point = pivot + radius * np.array([np.cos(angle), np.sin(angle), 0.0])
            point[2] = height
            yield from self.mover.to(point, yaw, max_steps=2, speed=0.02)
            q = float(self.d.qpos[adr])
            if (on and q >= target) or (not on and q <= target):
                break
        yield from self.mover.to(raised(self.env.tcp_pose()[:3, 3], 0.08), yaw, tolerance=0.02)

