"""What every scripted skill stands on: the environment, the mover, and geometry helpers.

Each skill (``pick_place``, ``drawers``, ``knobs``) is a generator of commands that reads
the simulator's ground truth as it goes (where the grasp site is now, how far the drawer
has moved), so it adapts to how the previous steps actually turned out instead of
replaying a fixed trajectory. Randomised grasp offsets, heights and speeds make every
demonstration different.
"""

from __future__ import annotations

import numpy as np

from roboreel.schemas.errors import RoboreelError

from ..env import PandaEnv
from ..world.parts import Articulation, Part
from .motion import Mover, closest_equivalent_yaw


class SkillFailed(RoboreelError, RuntimeError):
    """A skill could not do its job (e.g. the object slipped); the episode is a failure."""


def raised(point: np.ndarray, dz: float) -> np.ndarray:
    return point + np.array([0.0, 0.0, dz])


def horizontal_grasp(pointing: np.ndarray) -> np.ndarray:
    """TCP orientation with the hand pointing along horizontal ``pointing`` and the fingers closing vertically."""
    z = pointing / np.linalg.norm(pointing)
    y = np.array([0.0, 0.0, 1.0])
    x = np.cross(y, z)
    return np.column_stack([x, y, z])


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
