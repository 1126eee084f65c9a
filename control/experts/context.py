"""What every scripted skill stands on: the environment, the mover, and geometry helpers.

Each skill (``pick_place``, ``drawers``, ``knobs``) is a generator of commands that reads
the simulator's ground truth as it goes (where the grasp site is now, how far the drawer
has moved), so it adapts to how the previous steps actually turned out instead of
replaying a fixed trajectory. Randomised grasp offsets, heights and speeds make every
demonstration different.
"""

from __future__ import annotations

import mujoco
import numpy as np

from roboreel.schemas.errors import RoboreelError

from .. import panda
from ..env import PandaEnv
from ..world.parts import Articulation, Part, outline_distance
from .motion import Mover, closest_equivalent_yaw

#: m of opening beyond the grasped width, per finger
PRESHAPE_MARGIN = 0.015
LIFT = 0.16  # m above the table top, at least, when travelling
# m kept between what hangs under the TCP and the tops of the parts it passes over: under a load the
# servoed TCP sags a couple of centimetres below its target while it travels.
CLEARANCE = 0.06
FINGERS_BELOW_TCP = 0.025  # m from the TCP (the pads' centre) down to the open fingertips
HAND_RADIUS = 0.05  # m: half the open hand's extent, for the parts an empty hand passes over


class SkillFailed(RoboreelError, RuntimeError):
    """A skill could not do its job (e.g. the object slipped); the episode is a failure."""


def preshape(width: float) -> float:
    """The gripper command that opens the fingers just wider than ``width`` (plus a margin each side):
    fingers that close a short way push a light object (a pot by its handle) less before they grip."""
    opening = min(panda.FINGER_OPEN, width / 2 + PRESHAPE_MARGIN)
    return -1.0 + 2.0 * (panda.FINGER_OPEN - opening) / (panda.FINGER_OPEN - panda.FINGER_SQUEEZE)


def raised(point: np.ndarray, dz: float) -> np.ndarray:
    return point + np.array([0.0, 0.0, dz])


def horizontal_grasp(pointing: np.ndarray, roll: float = 0.0) -> np.ndarray:
    """TCP orientation with the hand pointing along horizontal ``pointing`` and the fingers closing vertically, or
    ``roll`` (rad) off vertical: the hand is 21 cm wide along the fingers' axis, so rolled it takes less height."""
    z = pointing / np.linalg.norm(pointing)
    y = np.array([0.0, 0.0, 1.0])
    x = np.cross(y, z)
    c, s = np.cos(roll), np.sin(roll)
    return np.column_stack([c * x + s * y, -s * x + c * y, z])


def yaw_of(rot: np.ndarray) -> float:
    return float(np.arctan2(rot[1, 0], rot[0, 0]))


class SkillContext:
    def __init__(self, env: PandaEnv, mover: Mover, rng: np.random.Generator) -> None:
        self.env = env
        self.m = env.model
        self.d = env.data
        self.mover = mover
        self.rng = rng
        self.base = env.base_pos
        self.finger_yaw0 = float(np.arctan2(mover.down[1, 1], mover.down[0, 1]))  # finger axis at yaw 0

    # --- geometry helpers ------------------------------------------------------------------
    def world_to_base(self, p: np.ndarray) -> np.ndarray:
        return p - self.base

    def gripper_yaw_for_finger_axis(self, axis_world: np.ndarray) -> float:
        """The command yaw that makes the fingers close along ``axis_world`` (nearest to the current yaw)."""
        wanted = float(np.arctan2(axis_world[1], axis_world[0])) - self.finger_yaw0
        current = yaw_of(self.env.tcp_pose()[:3, :3] @ self.mover.down.T)
        return closest_equivalent_yaw(wanted, current)

    def body_id(self, part: Part) -> int:
        return self.m.body(part.body).id

    def site_pos(self, name: str) -> np.ndarray:
        return self.d.site(name).xpos.copy()

    def joint(self, art: Articulation) -> tuple[int, int]:
        joint = self.m.joint(art.joint)
        return joint.id, joint.qposadr[0]

    def drawer_out(self, art: Articulation) -> np.ndarray:
        """The horizontal unit vector (world) a drawer slides out along."""
        out = self.d.xaxis[self.m.joint(art.joint).id].copy()
        out[2] = 0.0
        return out / np.linalg.norm(out)

    def open_above(self, point: np.ndarray, part: Part, height: float = 0.3) -> bool:
        """Whether nothing but ``part`` and the robot is above ``point`` (world) for ``height``: a hand coming down
        there meets no drawer pulled out over it, no shelf board."""
        return self.above(point, height) in (-1, self.body_id(part))

    def above(self, point: np.ndarray, height: float = 0.3) -> int:
        """The root body of the first thing but the robot above ``point`` (world) within ``height``, or -1."""
        geom, down = np.zeros(1, np.int32), np.array([0.0, 0.0, -1.0])
        robot = self.m.body_rootid[self.m.body(self.env.scene.robot.hand_body).id]
        start, left = point + np.array([0.0, 0.0, height]), height
        while True:  # the arm may be over the point now: look past it
            distance = mujoco.mj_ray(self.m, self.d, start, down, None, 1, -1, geom)
            if distance < 0 or distance >= left:
                return -1
            root = int(self.m.body_rootid[self.m.geom_bodyid[geom[0]]])
            if root != robot:
                return root
            start, left = start + down * (distance + 1e-4), left - distance - 1e-4

    def point_clearance(self, point: np.ndarray, skip: tuple[Part, ...] = ()) -> float:
        """How far (m) ``point`` (world) stays outside the bases of the parts standing on the table."""
        return min((self.gap_to(part, point) for part in self.standing() if part not in skip), default=np.inf)

    def standing(self) -> list[Part]:
        """The parts that stand on the table (or the floor): everything but the support itself."""
        return [
            p for p in self.env.scene.parts.values() if p.height > 0.0 and not p.category.endswith(("table", "floor"))
        ]

    def gap_to(self, part: Part, point: np.ndarray) -> float:
        """How far (m) ``point`` (world, its xy) lies outside ``part``'s base: a box-shaped part's outline (a
        cabinet's disc reaches far past its sides), a round one's footprint disc."""
        body = self.body_id(part)
        offset = point[:2] - self.d.xpos[body][:2]
        if part.outline is None:
            return float(np.linalg.norm(offset)) - part.footprint
        return outline_distance(offset, yaw_of(self.d.xmat[body].reshape(3, 3)), part.outline)

    def axis_clearance(self, point: np.ndarray, axis: np.ndarray, reach: float, skip: tuple[Part, ...] = ()) -> float:
        """How far (m) the two points ``reach`` either side of ``point`` (world) along horizontal ``axis`` stay
        outside the footprints of the parts standing on the table (negative: inside one). Skills use it to turn
        the hand so that its open fingers, or its whole length, keep off the neighbours of what it works on."""
        ends = [point[:2] + sign * reach * axis[:2] for sign in (1.0, -1.0)]
        gaps = [
            float(np.linalg.norm(end - self.d.xpos[self.body_id(part)][:2])) - part.footprint
            for part in self.env.scene.parts.values()
            if part not in skip and part.height > 0.0 and not part.category.endswith(("table", "floor"))
            for end in ends
        ]
        return min(gaps, default=np.inf)

    def pass_over(
        self, start: np.ndarray, end: np.ndarray, hanging: float, radius: float, exclude: tuple[str, ...]
    ) -> float:
        """TCP height (base frame) at which whatever hangs ``hanging`` below the TCP, ``radius`` wide, moving
        from ``start`` to ``end`` (xy, base frame) clears every part whose footprint comes near that path."""
        top = LIFT - hanging  # nothing to clear: the usual travel height
        segment = end - start
        length2 = float(segment @ segment) or 1.0
        for other in self.env.scene.parts.values():
            if other.name in exclude:
                continue
            pos = self.world_to_base(self.d.xpos[self.body_id(other)])
            t = float(np.clip((pos[:2] - start) @ segment / length2, 0.0, 1.0))
            if np.linalg.norm(pos[:2] - (start + t * segment)) < other.footprint + radius:
                top = max(top, pos[2] + other.height)
        return top + CLEARANCE + hanging
