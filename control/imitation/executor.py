"""ORION's plan executed by the robot, as a policy of the robot loop: it sees what any policy sees, and commands.

At the first observation of a step the policy localizes the plan's objects in the robot cameras'
segmented depth (``observe``), matches the scene to the step's keyframe by its contacts, and
works out where the target goes (``step_motion``). It then drives the TCP with ``ee_delta``
commands (at most ``SPEED`` a step): above the grasp point, down to it, closes, carries the
target along its poses (the TCP turning with it), opens, and rises, then the next step; with
the grasp from the plan's hand node, the target held at the height the hand held it, its fingers
turned to close across it where it is narrowest (``grasp``). Why a
rollout went wrong is kept (``failure``): no keyframe matched, a poor registration.
"""

from __future__ import annotations

import collections
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from roboreel.schemas.builders import frame_pose, quat_to_matrix
from roboreel.schemas.command import Command
from roboreel.schemas.messages import ObjectGraph

from ..experts.motion import rotvec_from_matrix
from ..policy import Decision, Observation
from ..state_messages import BASE_FRAME
from .grasp import centred, finger_turn, grasp_point, narrowest
from .observe import object_clouds
from .step_motion import step_motion
from .steps import Step, contacts, matching_keyframe, steps

SPEED = 0.015  # m a control step at the most
ARRIVED = 0.01  # m: a waypoint this close is reached
#: m: the points a carry passes through between its start and its end are reached this near: each one reached
#: exactly, a carry of two mugs outlasted 1,200 control steps
VIA = 0.02
#: A TCP that moved less than ``STALLED`` m over the last ``STALL_STEPS`` control steps within ``NEARLY`` m of its
#: waypoint has arrived as near as it gets: ``ee_delta`` steps from where the TCP is, and under a held mug's weight
#: the joint impedance sags by about a centimetre, which steps that small never make up.
STALL_STEPS, STALLED, NEARLY = 5, 0.001, 0.025
ABOVE = 0.10  # m above the grasp point to come down from, and to rise to after letting go
#: m: how far under the grasp point the fingertips reach (what stands lower beside the target is no obstacle)
FINGERTIP = 0.01
GRIP_STEPS = 12  # control steps to close or open the gripper, holding still
FITNESS = 0.3  # a registration fitting fewer of its points than this is a failure, not a motion
CONTACT = 0.02  # m: two objects' clouds this close touch (the plan's own default, ``PlanSettings.contact``)


@dataclass(frozen=True)
class Waypoint:
    tcp: np.ndarray  # (4, 4) in the robot's base frame
    gripper: float
    hold: int = 0  # control steps to stay once there (the gripper closing or opening)
    within: float = ARRIVED  # m: this near is there (a point the carry passes through needs no more than VIA)


class PlanPolicy:
    """The plan ``graphs`` executed seeing the parts ``ids`` names in ``cameras`` (their clouds fused);
    ``to_reference`` False: each step makes the video's motion from where its target is, whatever the reference
    (the hand-motion baseline)."""

    def __init__(
        self,
        graphs: list[ObjectGraph],
        ids: Mapping[str, int],
        cameras: Sequence[str],
        robot: str = "panda",
        to_reference: bool = True,
    ) -> None:
        self.graphs, self.ids, self.cameras, self.robot = graphs, dict(ids), tuple(cameras), robot
        self.to_reference = to_reference
        self.plan_steps = steps(graphs)
        #: the objects the plan moves or moves onto: a scene is matched to a keyframe by their contacts
        self._moved = frozenset(n for s in self.plan_steps for n in (s.target, s.reference) if n is not None)
        self.failure = ""
        self.reset()

    def reset(self, language: str = "") -> None:
        self._remaining = list(self.plan_steps)
        self._waypoints: Iterator[Waypoint] | None = None
        self._current: Waypoint | None = None
        self._held = 0
        self._trail: collections.deque[np.ndarray] = collections.deque(maxlen=STALL_STEPS)
        self.failure = "" if self.plan_steps else "the plan has no step: no object moves between its keyframes"

    def act(self, observation: Observation) -> Decision:
        seen = {k.removeprefix(f"{self.robot}/"): v for k, v in observation.items()}
        tcp = self._tcp(seen)
        if self._current is None:
            self._current = self._next(seen, tcp)
            self._trail.clear()  # stalled on this waypoint, not still on the last
        if self._current is None:  # done, or failed: stay
            return Decision(Command("ee_delta", np.zeros(6), -1.0 if not self._remaining else 1.0))
        target = self._current
        error = target.tcp[:3, 3] - tcp[:3, 3]
        turn = rotvec_from_matrix(target.tcp[:3, :3] @ tcp[:3, :3].T)
        self._trail.append(tcp[:3, 3])
        if np.linalg.norm(error) < target.within or self._stalled(float(np.linalg.norm(error))):
            self._held += 1
            if self._held > target.hold:
                self._current, self._held = None, 0
        move = error if np.linalg.norm(error) <= SPEED else error * (SPEED / np.linalg.norm(error))
        return Decision(Command("ee_delta", np.concatenate([move, np.clip(turn, -0.1, 0.1)]), target.gripper))

    def _stalled(self, error: float) -> bool:
        trail = self._trail
        return error < NEARLY and len(trail) == STALL_STEPS and float(np.linalg.norm(trail[-1] - trail[0])) < STALLED

    def _next(self, seen: Mapping, tcp: np.ndarray) -> Waypoint | None:
        if self._waypoints is not None:
            following = next(self._waypoints, None)
            if following is not None:
                return following
        if not self._remaining or self.failure:
            return None
        step = self._remaining.pop(0)
        self._waypoints = self._plan(step, seen, tcp)
        return next(self._waypoints, None) if self._waypoints is not None else None

    def _plan(self, step: Step, seen: Mapping, tcp: np.ndarray) -> Iterator[Waypoint] | None:
        clouds = object_clouds(seen, self.cameras, self.ids)
        base = frame_pose(seen["tf"], BASE_FRAME)
        objects = {o.name for o in self.graphs[0].objects}
        touching = contacts({n: c for n, c in clouds.items() if n in objects}, CONTACT)
        if matching_keyframe(self.graphs, frozenset(frozenset(pair) for pair in touching), self._moved) is None:
            self.failure = "no keyframe matched the scene's contacts"
            return None
        motion = step_motion(self.graphs, step, clouds, to_reference=self.to_reference)
        worst = min([motion.start.fitness] + ([motion.reference.fitness] if motion.reference else []))
        if worst < FITNESS:
            self.failure = f"registration fitness {worst:.2f} below {FITNESS}"
            return None
        to_base = np.linalg.inv(base)
        first = motion.poses[0]
        others = [c for n, c in clouds.items() if n != step.target]
        grasp, down = self._grasp(step, first, clouds[step.target], np.concatenate([np.zeros((0, 3)), *others]),
                                  to_base, tcp[:3, :3])  # fmt: skip

        def tcp_at(pose: np.ndarray, lift: float = 0.0) -> np.ndarray:
            out = np.eye(4)
            out[:3, :3] = (to_base[:3, :3] @ pose[:3, :3] @ first[:3, :3].T @ to_base[:3, :3].T) @ down
            out[:3, 3] = (to_base @ np.append(pose[:3, :3] @ grasp + pose[:3, 3], 1.0))[:3] + np.array([0, 0, lift])
            return out

        def waypoints() -> Iterator[Waypoint]:
            yield Waypoint(tcp_at(first, ABOVE), -1.0)
            yield Waypoint(tcp_at(first), -1.0, GRIP_STEPS)
            yield Waypoint(tcp_at(first), 1.0, GRIP_STEPS)
            for pose in motion.poses[1:-1]:
                yield Waypoint(tcp_at(pose), 1.0, within=VIA)
            yield Waypoint(tcp_at(motion.poses[-1]), 1.0)
            yield Waypoint(tcp_at(motion.poses[-1]), -1.0, GRIP_STEPS)
            yield Waypoint(tcp_at(motion.poses[-1], ABOVE), -1.0)

        return waypoints()

    def _grasp(
        self,
        step: Step,
        first: np.ndarray,
        seen: np.ndarray,
        others: np.ndarray,
        to_base: np.ndarray,
        down: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The grasp point in the plan's coordinates (``first`` carries them into the world) and the TCP's
        orientation over the grasp (in the base frame): its fingers turned from ``down`` to close across the
        target's cloud ``seen`` (world) where it is narrowest and the other objects' points ``others`` leave them
        room, centred on it."""
        grasp = grasp_point(self.graphs[step.keyframe], step.target)
        world = first[:3, :3] @ grasp + first[:3, 3]
        across = narrowest(seen, others, float(world[2]) - FINGERTIP)
        if across is None:
            return grasp, down
        world = centred(world, across)
        turn = Rotation.from_rotvec([0.0, 0.0, finger_turn(to_base[:3, :3].T @ down[:, 1], across.direction)])
        in_base = to_base[:3, :3] @ turn.as_matrix() @ to_base[:3, :3].T
        return first[:3, :3].T @ (world - first[:3, 3]), in_base @ down

    def _tcp(self, seen: Mapping) -> np.ndarray:
        pose = seen["ee_pose"].pose
        out = np.eye(4)
        q = pose.orientation
        out[:3, :3] = quat_to_matrix([q.w, q.x, q.y, q.z])
        out[:3, 3] = [pose.position.x, pose.position.y, pose.position.z]
        return out
