"""A simulated video demonstration: a floating hand moves a task's objects, watched by a camera of its own.

This is the ``sim:TASK`` video source: a ``roboreel.schemas.video.VideoSource`` that
``roboreel.recorder.video.record_video`` records like any camera (``reel record-video``
opens it). It lives in control because it needs the task library and the MuJoCo world.

Video imitation must learn from demonstrations in which no robot acts, so the robot is
parked at its home pose and a disembodied two-finger hand (three mocap bodies: a palm and
two fingers) performs the task's ``On`` / ``In`` goals by pick-and-place, seen by a
``demo`` camera that is none of the robot's. The task's own scene builder, layout sampler
and predicate evaluator are reused, so the scene, the initial layouts and the success
test are those of the robot's episodes for the same task.

How the hand moves the object, and why: the hand is visual only (it collides with
nothing, so an infinitely strong mocap body never shoves the scene) and holds what it
grasps through a MuJoCo weld equality between palm and object, switched on when the
fingers have closed and off when they open. The object stays a free body under physics
the whole time: it is pulled along by the constraint, collides while carried, and drops
the last centimetre onto its target and settles there on its own. Carrying it
kinematically (writing its pose) would be as simple but would teleport it through
whatever it touches; a physical finger grasp would need the robot's contact tuning for a
hand that is not the robot's.

The motion is paced to fill the requested number of frames: each pick-and-place gets an
equal share of the time, split over its phases in fixed proportions, with minimum-jerk
moves, so a short clip is a fast demonstration and a long one a slow one.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import mujoco
import numpy as np

from roboreel.control import panda
from roboreel.control.tasks.loader import dump_yaml
from roboreel.control.tasks.predicates import Area, PredicateEvaluator, resolve_place, resting_point
from roboreel.control.tasks.registry import get_task
from roboreel.control.tasks.sampling import LayoutSampler, yaw_quat
from roboreel.control.tasks.spec import Predicate, TaskSpec
from roboreel.control.world.cameras import CameraRig, extrinsics, intrinsics, look_at_quat
from roboreel.control.world.robot import joint_addresses
from roboreel.control.world.scene import PHYSICS_DT, TABLE_TOP, Scene, build_scene
from roboreel.replay.robots import panda as panda_description
from roboreel.schemas.builders import depth_to_mm
from roboreel.schemas.video import Attachment, Intrinsics, SourceInfo, VideoFrame, VideoSourceError

from .video_scenery import Background, background, dress

CAMERA = "demo"
#: The demo camera: front right of the table, high enough to see into a basket, looking at the table centre (the
#: default; ``reel record-video --camera-eye --camera-target`` films from elsewhere).
CAMERA_EYE = (0.55, -0.35, 1.5)
CAMERA_TARGET = (-0.04, 0.0, TABLE_TOP)
#: Without an eye given: the front right's, then its mirror image (the front left), the first that sees the task
DEFAULT_EYES = [np.array(CAMERA_EYE), np.array(CAMERA_EYE) * [1.0, -1.0, 1.0]]
CAMERA_FOVY = 45.0
HAND, FINGERS = "demo_hand", ("demo_finger_left", "demo_finger_right")
#: The hand's name among the segmentation ids a sim video's metadata lists (``segmentation_ids``).
HAND_ID = "hand"
GRASP = "demo_grasp"
SETTLE_SECONDS = 0.3  # as the robot env: objects drop the 2 mm the sampler leaves under them
APPROACH = 0.12  # m above a grasp or place point
CLEARANCE = 0.05  # m between a carried object's bottom and the tops of the parts it passes over
REACH = 0.06  # m: a part whose footprint comes this near the carry's line is passed over
DROP = 0.012  # m between the object's bottom and its target when it is let go
FINGER_HALF = (0.010, 0.006, 0.035)  # half extents of a finger box (m)
FINGER_OPEN = 0.045  # m from the hand's centre to each finger, open
MIN_SECONDS_PER_PLACEMENT = 2.0  # faster and the weld drags the object visibly behind the hand
HOLD_START, HOLD_END = 0.08, 0.14  # share of the clip the scene rests before and after the demonstration
#: Each pick-and-place phase and its share of the time.
PHASES = {
    "reach": 1.2,
    "descend": 0.8,
    "close": 0.4,
    "lift": 0.8,
    "carry": 1.4,
    "lower": 0.8,
    "release": 0.4,
    "retreat": 0.6,
}
_SKIN, _NAIL = (0.86, 0.66, 0.56, 1.0), (0.72, 0.50, 0.42, 1.0)


def _add_hand(spec: mujoco.MjSpec) -> None:
    """Palm and fingers as visual-only mocap bodies; the palm's origin is the point between the fingertips."""
    box, capsule = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CAPSULE
    visual = {"contype": 0, "conaffinity": 0}
    palm = spec.worldbody.add_body(name=HAND, pos=[0.0, 0.0, 2.0], mocap=True)
    top = 2 * FINGER_HALF[2]
    palm.add_geom(type=box, size=[0.018, 0.058, 0.012], pos=[0, 0, top + 0.012], rgba=list(_SKIN), **visual)
    palm.add_geom(type=capsule, size=[0.022, 0.06], pos=[0, 0, top + 0.1], rgba=list(_SKIN), **visual)  # the wrist
    for name in FINGERS:
        finger = spec.worldbody.add_body(name=name, pos=[0.0, 0.0, 2.0], mocap=True)
        finger.add_geom(type=box, size=list(FINGER_HALF), pos=[0, 0, FINGER_HALF[2]], rgba=list(_NAIL), **visual)


def _above(point: np.ndarray, dz: float) -> np.ndarray:
    return point + np.array([0.0, 0.0, dz])


def _min_jerk(s: float) -> float:
    return s * s * s * (10 - 15 * s + 6 * s * s)


class SimDemonstrator:
    """``sim:TASK``: a floating hand performs ``task``'s placement goals in ``frames`` frames at ``fps``."""

    def __init__(
        self,
        task: str | TaskSpec,
        *,
        frames: int = 60,
        fps: float = 10.0,
        image_size: int = 128,
        seed: int = 0,
        camera_eye: tuple[float, float, float] | None = None,
        camera_target: tuple[float, float, float] = CAMERA_TARGET,
        scenery: str = "plain",
    ) -> None:
        self.task = get_task(task) if isinstance(task, str) else task
        # no eye given: the front right's, or its mirror image (front left) where that one's view is blocked
        eyes = [np.asarray(camera_eye, dtype=np.float64)] if camera_eye is not None else DEFAULT_EYES
        eye, target = eyes[0], np.asarray(camera_target, dtype=np.float64)
        if eye.shape != (3,) or target.shape != (3,) or np.linalg.norm(eye - target) < 1e-3:
            raise VideoSourceError(f"the camera's eye {tuple(eye)} and target {tuple(target)}: two different points "
                                   "X,Y,Z in the world (m)")  # fmt: skip
        self._placements = self._placement_goals(self.task)
        seconds = (frames - 1) / fps
        needed = len(self._placements) * MIN_SECONDS_PER_PLACEMENT / (1 - HOLD_START - HOLD_END)
        if seconds < needed:
            raise VideoSourceError(
                f"sim:{self.task.name} needs at least {math.ceil(needed * fps) + 1} frames at {fps:g} fps "
                f"({MIN_SECONDS_PER_PLACEMENT:g} s per placement); raise --frames or lower --fps"
            )
        self._frames, self._fps = frames, fps
        self._substeps = max(1, round(1 / (fps * PHYSICS_DT)))
        self._scene, spec = self._compose(self.task, eye, target, background(scenery))
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self._seed = seed
        self._sampler = LayoutSampler(self.model, self.task, self._scene.parts)
        self._goal = PredicateEvaluator(self.model, self.task, self._scene.parts, self.task.goal)
        self._hand = self.model.body(HAND).mocapid[0]
        self._fingers = [self.model.body(name).mocapid[0] for name in FINGERS]
        self._weld = self.model.equality(GRASP).id
        # Geoms added here come after the scene's, so the scene's geom -> part table still holds for its geoms; the
        # hand's get an id of their own, so a plan built from the video sees where the hand touches.
        part_ids = np.zeros(self.model.ngeom, np.int32)
        part_ids[: len(self._scene.geom_part_ids)] = self._scene.geom_part_ids
        hand_id = max(self._scene.part_ids.values(), default=0) + 1
        hand_bodies = {self.model.body(name).id for name in (HAND, *FINGERS)}
        part_ids[[g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] in hand_bodies]] = hand_id
        segmented = {**self._scene.part_ids, HAND_ID: hand_id}
        self._rig = CameraRig(self.model, image_size, part_ids)
        k = intrinsics(self.model, CAMERA, image_size, image_size)
        self.info = SourceInfo(
            description=f"sim:{self.task.name}",
            camera=CAMERA,
            intrinsics=Intrinsics.from_matrix(k, image_size, image_size),
            fps=fps,
            frame_count=frames,
            task_id=self.task.name,
            language=self.task.language,
            seed=seed,
            attachments=(
                Attachment("model.xml", spec.to_xml().encode(), "application/xml"),
                Attachment("task.yaml", dump_yaml(self.task).encode(), "application/yaml"),
            ),
            # Segmentation pixels hold these ids: the episode says which object each one is.
            extra={
                "demonstrator": "floating_hand",
                "segmentation_ids": ",".join(f"{name}={i}" for name, i in segmented.items()),
                "camera_target": ",".join(f"{v:g}" for v in target),
                "background": scenery,
            },
        )
        hidden = []
        for eye in eyes:
            camera = self.model.camera(CAMERA).id
            self.model.cam_pos[camera], self.model.cam_quat[camera] = eye, look_at_quat(eye, target)
            hidden = self._hidden(segmented)
            if not hidden:
                break
        if hidden:
            raise VideoSourceError(
                f"sim:{self.task.name}: the camera at {','.join(f'{v:g}' for v in eye)} looking at "
                f"{','.join(f'{v:g}' for v in target)} does not see {', '.join(hidden)} in the first frame (hidden "
                "behind another part or out of view): give --camera-eye X,Y,Z and --camera-target X,Y,Z"
            )
        self.info.extra["camera_eye"] = ",".join(f"{v:g}" for v in eye)

    # --- building --------------------------------------------------------------------------
    @staticmethod
    def _placement_goals(task: TaskSpec) -> list[Predicate]:
        placements = [p for p in task.goal if p.name in ("On", "In")]
        if not placements or len(placements) != len(task.goal):
            raise VideoSourceError(
                f"the simulated demonstrator performs On/In goals by pick-and-place; task {task.name!r} asks for "
                f"{' & '.join(map(str, task.goal)) or 'nothing'}"
            )
        return placements

    def _hidden(self, ids: dict[str, int]) -> list[str]:
        """The parts the hand moves or places on that the camera does not see in the first frame: a plan can be
        built only from what the video shows."""
        self._reset()
        seen = set(np.unique(self._rig.render(self.data, CAMERA).segmentation).tolist())
        named = {a for goal in self._placements for a in goal.args}
        wanted = [n for n in self._scene.parts if n in named or any(a.startswith(n + "_") for a in named)]
        return [n for n in wanted if ids[n] not in seen]

    @staticmethod
    def _compose(
        task: TaskSpec, eye: np.ndarray, target: np.ndarray, scenery: Background
    ) -> tuple[Scene, mujoco.MjSpec]:
        """The task's scene plus the hand, the weld and the demo camera, dressed in ``scenery``.

        ``build_scene`` returns a compiled model and its MJCF, not the spec, so the spec is
        parsed back from the MJCF; MJCF written by ``to_xml`` loses the robot's mesh folder,
        which is set again. Bodies added after the scene's keep the scene's ids in front.
        """
        scene = build_scene(task, scenery.look())
        spec = mujoco.MjSpec.from_string(scene.xml)
        spec.meshdir = str(panda_description().collision_meshes)
        table = next((p.body for p in scene.parts.values() if "table" in p.category and not p.movable), None)
        if table is not None:
            dress(spec, table, scenery)
        quat = look_at_quat(eye, target)
        spec.worldbody.add_camera(name=CAMERA, pos=eye.tolist(), quat=quat.tolist(), fovy=CAMERA_FOVY)
        _add_hand(spec)
        # One weld for every grasp: each grasp points it at the object it takes (name2 is the first one).
        first = scene.parts[task.goal[0].args[0]].body
        weld = spec.add_equality(
            name=GRASP, type=mujoco.mjtEq.mjEQ_WELD, name1=HAND, name2=first, objtype=mujoco.mjtObj.mjOBJ_BODY
        )
        weld.active = False
        weld.solref = [0.01, 1.0]
        return scene, spec

    def _reset(self) -> None:
        """Lay the task out as the robot env does, with the robot held at home and the hand above the table."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        names = self._scene.robot
        arm_q, _ = joint_addresses(m, names.arm_joints)
        finger_q, _ = joint_addresses(m, names.finger_joints)
        d.qpos[arm_q], d.qpos[finger_q] = panda.HOME, panda.FINGER_OPEN
        d.ctrl[[m.actuator(a).id for a in names.arm_actuators]] = panda.HOME
        d.ctrl[m.actuator(names.gripper_actuator).id] = panda.FINGER_OPEN
        self._sampler.apply(d, np.random.default_rng(self._seed))  # as PandaEnv.reset(seed): the same layout
        self._set_hand(np.array([0.0, 0.0, TABLE_TOP + 0.4]), 0.0, FINGER_OPEN)
        mujoco.mj_step(m, d, nstep=round(SETTLE_SECONDS / PHYSICS_DT))
        d.time = 0.0
        mujoco.mj_forward(m, d)
        self._goal.remember_start(d)

    # --- the hand --------------------------------------------------------------------------
    def _set_hand(self, pos: np.ndarray, yaw: float, opening: float) -> None:
        d = self.data
        quat = yaw_quat(yaw)
        d.mocap_pos[self._hand], d.mocap_quat[self._hand] = pos, quat
        across = np.array([-math.sin(yaw), math.cos(yaw), 0.0])  # the hand's y axis: the fingers close along it
        for side, finger in zip((1.0, -1.0), self._fingers, strict=True):
            d.mocap_pos[finger], d.mocap_quat[finger] = pos + side * opening * across, quat

    def _hand_state(self) -> tuple[np.ndarray, float, float]:
        d = self.data
        pos = d.mocap_pos[self._hand].copy()
        q = d.mocap_quat[self._hand]
        yaw = 2 * math.atan2(q[3], q[0])
        opening = float(np.linalg.norm(d.mocap_pos[self._fingers[0]] - pos))
        return pos, yaw, opening

    def _move(self, pos: np.ndarray, yaw: float, opening: float, steps: int) -> Iterator[None]:
        """Minimum-jerk move of the hand (position, yaw the short way round, finger opening); one physics step each."""
        start, yaw0, open0 = self._hand_state()
        turn = (yaw - yaw0 + math.pi) % (2 * math.pi) - math.pi
        for k in range(1, steps + 1):
            s = _min_jerk(k / steps)
            self._set_hand(start + s * (pos - start), yaw0 + s * turn, open0 + s * (opening - open0))
            mujoco.mj_step(self.model, self.data)
            yield

    def _grasp(self, body: int) -> None:
        """Weld ``body`` to the palm where it is now (MuJoCo's weld holds body2's pose in body1's frame)."""
        m, d = self.model, self.data
        palm = m.body(HAND).id
        m.eq_obj2id[self._weld] = body
        inverse = np.zeros(4)
        mujoco.mju_negQuat(inverse, d.xquat[palm])
        relquat = np.zeros(4)
        mujoco.mju_mulQuat(relquat, inverse, d.xquat[body])
        m.eq_data[self._weld, 0:3] = 0.0  # anchor at body2's origin
        m.eq_data[self._weld, 3:6] = d.xmat[palm].reshape(3, 3).T @ (d.xpos[body] - d.xpos[palm])
        m.eq_data[self._weld, 6:10] = relquat
        d.eq_active[self._weld] = 1

    def _pick_place(self, goal: Predicate, steps: int) -> Iterator[None]:
        m, d, parts = self.model, self.data, self._scene.parts
        part = parts[goal.args[0]]
        body = m.body(part.body).id
        share = {name: max(1, round(steps * w / sum(PHASES.values()))) for name, w in PHASES.items()}
        # Fingers close along the object's grasp axis (objects.py: (-sin(yaw), cos(yaw)) in the object frame).
        gy = part.extra.get("grasp_yaw", 0.0)
        axis = d.xmat[body].reshape(3, 3) @ np.array([-math.sin(gy), math.cos(gy), 0.0])
        yaw = math.atan2(axis[1], axis[0]) - math.pi / 2
        width = part.extra.get("grasp_width", 0.04)
        grip, opened = width / 2 + FINGER_HALF[1], min(FINGER_OPEN, width / 2 + 0.02)
        grasp = d.site(part.grasp_sites["grasp"]).xpos.copy()
        yield from self._move(_above(grasp, APPROACH), yaw, opened, share["reach"])
        yield from self._move(grasp, yaw, opened, share["descend"])
        yield from self._move(grasp, yaw, grip, share["close"])
        self._grasp(body)
        hanging = float(grasp[2] - d.xpos[body][2])  # grasp point above the object's bottom
        place = resolve_place(m, self.task, parts, goal.args[1], contain=goal.name == "In")
        xy = (0.0, 0.0)
        if isinstance(place, Area):  # the middle of the area's first box, as the scripted expert aims
            x0, y0, x1, y1 = place.boxes[0]
            xy = ((x0 + x1) / 2, (y0 + y1) / 2)
        target = resting_point(m, d, parts, place, xy)
        others = self._tops_under(grasp[:2], target[:2], part.name)
        carry_z = max(grasp[2] + APPROACH, max(others, default=TABLE_TOP) + CLEARANCE + hanging)
        yield from self._move(np.array([grasp[0], grasp[1], carry_z]), yaw, grip, share["lift"])
        held = d.mocap_pos[self._hand] - d.xpos[body]  # the yaw stays put from here: so does this offset
        yield from self._move(np.array([*(target + held)[:2], carry_z]), yaw, grip, share["carry"])
        yield from self._move(_above(target + held, DROP), yaw, grip, share["lower"])
        d.eq_active[self._weld] = 0
        yield from self._move(_above(target + held, DROP), yaw, opened, share["release"])
        yield from self._move(_above(target + held, DROP + APPROACH), yaw, opened, share["retreat"])

    def _tops_under(self, start: np.ndarray, end: np.ndarray, carried: str) -> list[float]:
        """The tops of the parts a carry from ``start`` to ``end`` (xy) passes over: those whose footprint comes
        within ``REACH`` of the straight line (clearing every part, a tall cabinet across the table among them, would
        lift the object out of the camera's view)."""
        m, d = self.model, self.data
        line = end - start
        tops = []
        for name, p in self._scene.parts.items():
            where = d.xpos[m.body(p.body).id]
            along = float(np.clip(np.dot(where[:2] - start, line) / max(float(np.dot(line, line)), 1e-9), 0.0, 1.0))
            if name != carried and np.linalg.norm(where[:2] - (start + along * line)) < p.footprint + REACH:
                tops.append(float(where[2] + p.height))
        return tops

    def _motion(self) -> Iterator[None]:
        """The whole clip, one item per physics step: rest, each pick-and-place, then rest for good."""
        total = (self._frames - 1) * self._substeps
        per_placement = round(total * (1 - HOLD_START - HOLD_END) / len(self._placements))
        for _ in range(round(total * HOLD_START)):
            mujoco.mj_step(self.model, self.data)
            yield
        for goal in self._placements:
            yield from self._pick_place(goal, per_placement)
        while True:
            mujoco.mj_step(self.model, self.data)
            yield

    # --- the source protocol ---------------------------------------------------------------
    def frames(self) -> Iterator[VideoFrame]:
        self._reset()
        start = time.time_ns()
        motion = self._motion()
        m, d = self.model, self.data
        for i in range(self._frames):
            if i:
                for _ in range(self._substeps):
                    next(motion)
                mujoco.mj_forward(m, d)
            view = self._rig.render(d, CAMERA)
            objects = {
                name: np.concatenate([d.xpos[b], d.xquat[b]])
                for name, b in ((n, m.body(p.body).id) for n, p in self._scene.parts.items())
            }
            goal = dict(zip(map(str, self.task.goal), self._goal.values(d), strict=True))
            yield VideoFrame(
                stamp_ns=start + round(d.time * 1e9),
                rgb=view.rgb,
                depth_mm=depth_to_mm(view.depth),
                camera_pose=extrinsics(d, CAMERA),
                segmentation=view.segmentation,
                objects=objects,
                goal=goal,
            )

    def close(self) -> None:
        self._rig.close()
