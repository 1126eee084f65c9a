"""Waypoint following for scripted experts, in the same action space a policy uses.

Experts act like an operator with perfect state: each step they read the simulator,
compute an ``ee_delta`` toward the current waypoint (speed-limited, randomised per
episode so demonstrations differ in timing) and send it through the very controller and
safety filter a policy would use. So every expert action is a valid training label.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import mujoco
import numpy as np

from ...schemas.command import Command
from ..env import PandaEnv

#: Fraction of a commanded ee_delta the impedance-servoed TCP covers per step (the servos lag the targets).
SERVO_RESPONSE = 0.25
#: Steps a move gets at least, whatever its length.
MIN_BUDGET = 80
#: Integral action for a loaded hand: the servos hold a load below their target (gravity compensation covers
#: the arm, not what it carries). Each step this fraction of the error off the path (and, on the last
#: stretch, of all the error) is added to an offset, bounded by ``MAX_OFFSET`` (m).
INTEGRAL_GAIN = 0.2
MAX_OFFSET = 0.03
#: A loaded hand that advances less than this fraction of its step along the path for ``STALL_STEPS`` steps in a
#: row is stalled: a 0.6 kg bottle held by its neck sags the servoed TCP further than a step, so a rise aimed a
#: step ahead never starts. Stalled, the error along the path is integrated too.
STALL_PROGRESS, STALL_STEPS = 0.1, 3
#: Metres per step the hand comes back toward its path: a hand swung far off it by a big turn (from pointing
#: into a cabinet to pointing down) that was sent straight back fought the turn and jammed.
MAX_CROSS = 0.02


def steps_for(distance: float, speed: float) -> int:
    """A step budget for a move of ``distance`` at ``speed`` per step, allowing for the servos' lag."""
    return int(distance / (speed * SERVO_RESPONSE)) + 30


def rotvec_from_matrix(rot: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.flatten())
    vel = np.zeros(3)
    mujoco.mju_quat2Vel(vel, quat, 1.0)
    return vel


def yaw_matrix(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass
class MotionStyle:
    """Per-episode randomness: speed and how long the gripper waits."""

    speed: float = 0.03  # m per policy step
    turn: float = 0.25  # rad per policy step
    grip_wait: int = 6  # steps to let the fingers close or open
    tolerance: float = 0.006

    @classmethod
    def sample(cls, rng: np.random.Generator) -> MotionStyle:
        return cls(
            speed=float(rng.uniform(0.022, 0.035)), turn=float(rng.uniform(0.2, 0.3)), grip_wait=int(rng.integers(5, 9))
        )


class Mover:
    """Yields commands that bring the TCP to poses; the caller steps the environment."""

    def __init__(self, env: PandaEnv, style: MotionStyle, down: np.ndarray) -> None:
        self.env = env
        self.style = style
        self.down = down  # TCP orientation (base frame) pointing the fingers at the table, yaw 0
        self.gripper = -1.0

    def orientation(self, yaw: float) -> np.ndarray:
        return yaw_matrix(yaw) @ self.down

    def to(
        self,
        pos: np.ndarray,
        yaw: float,
        *,
        max_steps: int | None = None,
        tolerance: float | None = None,
        speed: float | None = None,
    ) -> Iterator[Command]:
        """Move the TCP to ``pos`` (base frame) with the fingers down, rotated by ``yaw``."""
        yield from self.to_pose(pos, self.orientation(yaw), max_steps=max_steps, tolerance=tolerance, speed=speed)

    def to_pose(
        self,
        pos: np.ndarray,
        target_rot: np.ndarray,
        *,
        max_steps: int | None = None,
        tolerance: float | None = None,
        speed: float | None = None,
    ) -> Iterator[Command]:
        """Move the TCP to ``pos`` with orientation ``target_rot`` (both in the base frame).

        Without ``max_steps`` the move gets a budget from its length (at least ``MIN_BUDGET``
        steps): a fixed one cut long approaches short at slow speeds, and the skill then started
        from the wrong place. Each step aims ``speed`` ahead along the straight path from where the
        move began (see ``_carrot``), so the hand keeps the height it rose to; holding something,
        it also integrates the error the servos leave under the load."""
        tol = tolerance or self.style.tolerance
        step = speed or self.style.speed
        if max_steps is None:
            max_steps = max(MIN_BUDGET, steps_for(float(np.linalg.norm(pos - self.env.tcp_pose()[:3, 3])), step))
        start = self.env.tcp_pose()[:3, 3].copy()
        offset = np.zeros(3)  # integral action, while the hand holds something
        progress = _Progress(start, pos, step)
        for _ in range(max_steps):
            tcp = self.env.tcp_pose()
            error = pos - tcp[:3, 3]
            rot_error = rotvec_from_matrix(target_rot @ tcp[:3, :3].T)
            if np.linalg.norm(error) < tol and np.linalg.norm(rot_error) < 0.05:
                return
            carrot = self._carrot(start, pos, tcp[:3, 3], step)
            toward = carrot - tcp[:3, 3]
            last_stretch = np.array_equal(carrot, pos)  # aiming at the goal itself
            across = np.zeros(3) if last_stretch else _across(toward, pos - start)
            if self.gripper > 0:  # the error off the path or, on the last stretch or stalled, all of it
                stalled = progress.stalled(tcp[:3, 3])
                push = toward if last_stretch or stalled else across
                offset = np.clip(offset + INTEGRAL_GAIN * push, -MAX_OFFSET, MAX_OFFSET)
            width = float(np.linalg.norm(across))
            if width > MAX_CROSS:  # back onto the path by at most MAX_CROSS a step
                toward = toward - across * (1.0 - MAX_CROSS / width)
            turn = np.linalg.norm(rot_error)
            rotation = rot_error if turn <= self.style.turn else rot_error * (self.style.turn / turn)
            yield Command("ee_delta", np.concatenate([toward + offset, rotation]), self.gripper)

    @staticmethod
    def _carrot(start: np.ndarray, goal: np.ndarray, tcp: np.ndarray, step: float) -> np.ndarray:
        """The point ``step`` along the straight path from ``start`` to ``goal`` beyond the TCP's projection on it.

        Aiming there rather than straight at the goal corrects at once whatever the TCP has drifted off
        the path (a level carry sagging under its load, the servos lagging through a long traverse),
        so the hand keeps the height it rose to for clearing what it passes over."""
        path = goal - start
        length = float(np.linalg.norm(path))
        if length < 1e-9 or np.linalg.norm(goal - tcp) <= step:
            return goal
        direction = path / length
        along = float(np.clip((tcp - start) @ direction + step, 0.0, length))
        return start + along * direction

    def grip(self, value: float, steps: int | None = None) -> Iterator[Command]:
        """Open (-1) or close (1) the gripper and hold still while it moves."""
        self.gripper = value
        yield from self.hold(steps or self.style.grip_wait)

    def release(self, steps: int, opening: float = -1.0) -> Iterator[Command]:
        """Open the gripper gradually over ``steps``, to the command ``opening``: a squeeze let go at once jerks
        the fingers, and that flicks a small object off where it was set down."""
        anchor = self.env.tcp_pose()
        start = self.gripper
        for value in np.linspace(start, opening, steps + 1)[1:]:
            self.gripper = float(value)
            yield self._stay(anchor)
        yield from self.grip(opening)

    def hold(self, steps: int) -> Iterator[Command]:
        """Stay where the TCP is now for ``steps``. Each step aims back at that pose: a zero delta would only
        hold wherever the hand had drifted to (still moving after a descent, it sank a centimetre onto what it
        had just let go of)."""
        anchor = self.env.tcp_pose()
        for _ in range(steps):
            yield self._stay(anchor)

    def _stay(self, anchor: np.ndarray) -> Command:
        tcp = self.env.tcp_pose()
        rotation = rotvec_from_matrix(anchor[:3, :3] @ tcp[:3, :3].T)
        return Command("ee_delta", np.concatenate([anchor[:3, 3] - tcp[:3, 3], rotation]), self.gripper)


class _Progress:
    """How far a move gets along its straight path, step by step: whether it has stalled."""

    def __init__(self, start: np.ndarray, goal: np.ndarray, step: float) -> None:
        path = goal - start
        self.start, self.direction = start, path / max(float(np.linalg.norm(path)), 1e-9)
        self.least = STALL_PROGRESS * step
        self.along: float | None = None
        self.slow = 0

    def stalled(self, tcp: np.ndarray) -> bool:
        along = float((tcp - self.start) @ self.direction)
        self.slow = self.slow + 1 if self.along is not None and along - self.along < self.least else 0
        self.along = along
        return self.slow >= STALL_STEPS


def _across(vector: np.ndarray, path: np.ndarray) -> np.ndarray:
    """The part of ``vector`` perpendicular to ``path``."""
    direction = path / np.linalg.norm(path)
    return vector - (vector @ direction) * direction


def closest_equivalent_yaw(yaw: float, reference: float, period: float = np.pi) -> float:
    """The yaw equal to ``yaw`` modulo ``period`` (a parallel gripper is symmetric) nearest ``reference``."""
    return reference + (yaw - reference + period / 2) % period - period / 2
