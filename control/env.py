"""The simulated Panda as an environment: reset, step, observe, save and restore.

A gymnasium-like API over one compiled scene: ``reset(seed)`` samples the layout and
lets it settle with the robot holding its home pose; ``step(action)`` applies one policy
step (20 Hz by default) as 25 physics steps (500 Hz) of joint-impedance control, which
MuJoCo's actuators compute (see ``world.robot``).
``get_state``/``set_state`` capture the whole simulation (MuJoCo's integration state plus
the controller's targets), so the same actions from a restored state give the same
trajectory, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from . import panda
from .controller import Command, JointImpedanceController
from .safety import SafetyFilter, SafetyReport, Verdict
from .tasks.predicates import PredicateEvaluator
from .tasks.sampling import LayoutSampler
from .tasks.spec import TaskSpec
from .world.cameras import CameraFrame, CameraRig
from .world.robot import joint_addresses
from .world.scene import Look, Scene, build_scene

SETTLE_SECONDS = 0.3
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


@dataclass(frozen=True)
class EnvConfig:
    control_hz: float = 20.0
    physics_hz: float = 500.0
    cameras: tuple[str, ...] = ()
    image_size: int = 128
    binary_gripper: bool = False
    widen_placement: bool = False
    look: Look = field(default_factory=Look)
    distractors: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class EnvState:
    """Everything needed to continue a simulation exactly."""

    mujoco: np.ndarray
    joint_target: np.ndarray
    finger_target: float


class PandaEnv:
    def __init__(self, task: TaskSpec, config: EnvConfig | None = None) -> None:
        self.task = task
        self.config = config or EnvConfig()
        self.scene: Scene = build_scene(task, self.config.look, self.config.distractors)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        substeps = self.config.physics_hz / self.config.control_hz
        if abs(substeps - round(substeps)) > 1e-9 or abs(self.model.opt.timestep * self.config.physics_hz - 1) > 1e-9:
            raise ValueError("physics_hz must be 1/timestep (500) and a multiple of control_hz")
        self.substeps = round(substeps)
        names = self.scene.robot
        self._arm_q, self._arm_dof = joint_addresses(self.model, names.arm_joints)
        self._finger_q, _ = joint_addresses(self.model, names.finger_joints)
        self._arm_act = np.array([self.model.actuator(a).id for a in names.arm_actuators])
        self._grip_act = self.model.actuator(names.gripper_actuator).id
        self._tcp = self.model.body(names.tcp_body).id
        self.controller = JointImpedanceController(SafetyFilter(), binary_gripper=self.config.binary_gripper)
        self.sampler = LayoutSampler(self.model, task, self.scene.parts, widen=self.config.widen_placement)
        self.goal = PredicateEvaluator(self.model, task, self.scene.parts, task.goal)
        self.init = PredicateEvaluator(self.model, task, self.scene.parts, task.init)
        self._rig = (
            CameraRig(self.model, self.config.image_size, self.scene.geom_part_ids) if self.config.cameras else None
        )
        self.base_pos = np.array(self.scene.robot_base)
        self.steps = 0

    # --- episode ---------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        rng = np.random.default_rng(seed)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._arm_q] = panda.HOME
        self.data.qpos[self._finger_q] = panda.FINGER_OPEN
        self.controller.reset(panda.HOME)
        self.controller.safety.report = SafetyReport()
        self.placements = self.sampler.apply(self.data, rng)
        self._apply_targets()
        mujoco.mj_step(self.model, self.data, nstep=round(SETTLE_SECONDS * self.config.physics_hz))
        self.data.time = 0.0
        mujoco.mj_forward(self.model, self.data)
        self.goal.remember_start(self.data)
        self.steps = 0
        return self.observe()

    def step(self, command: Command) -> tuple[dict[str, np.ndarray], dict]:
        accepted = self.apply(command)
        self.advance(self.substeps)
        self.steps += 1
        goal = self.goal.values(self.data)
        info = {
            "accepted": accepted,
            "goal": dict(zip(map(str, self.task.goal), goal, strict=True)),
            "success": all(goal),
            "safety": self.controller.safety.report,
        }
        return self.observe(), info

    def apply(self, command: Command) -> Verdict:
        """Turn ``command`` into new servo targets (IK, safety filter); the verdict is false if it was rejected.

        ``step`` is ``apply`` then ``advance`` over one control period; a node that publishes
        state between physics steps (the robot node, at 100 Hz) calls the two itself.
        """
        accepted = self.controller.command(command, self.data.qpos[self._arm_q].copy())
        self._apply_targets()
        return accepted

    def advance(self, nstep: int) -> None:
        """Simulate ``nstep`` physics steps holding the current targets."""
        mujoco.mj_step(self.model, self.data, nstep=nstep)
        mujoco.mj_forward(self.model, self.data)  # observations of the state reached, not of the last substep

    @property
    def arm_qpos(self) -> np.ndarray:
        """Indices of the arm joints in ``data.qpos``."""
        return self._arm_q

    @property
    def arm_qvel(self) -> np.ndarray:
        """Indices of the arm joints in ``data.qvel`` (and ``qfrc_*``)."""
        return self._arm_dof

    @property
    def finger_qpos(self) -> np.ndarray:
        return self._finger_q

    def _apply_targets(self) -> None:
        self.data.ctrl[self._arm_act] = self.controller.joint_target
        self.data.ctrl[self._grip_act] = self.controller.finger_target

    # --- observations ----------------------------------------------------------------------
    def tcp_pose(self) -> np.ndarray:
        """4x4 TCP pose in the robot base frame, as the simulator measures it."""
        pose = np.eye(4)
        pose[:3, :3] = self.data.xmat[self._tcp].reshape(3, 3)
        pose[:3, 3] = self.data.xpos[self._tcp] - self.base_pos
        return pose

    def object_poses(self) -> dict[str, np.ndarray]:
        """Every part's pose in the world: x, y, z (bottom centre), qw, qx, qy, qz."""
        out = {}
        for name, part in self.scene.parts.items():
            body = self.model.body(part.body).id
            out[name] = np.concatenate([self.data.xpos[body], self.data.xquat[body]])
        return out

    def articulation_values(self) -> dict[str, dict[str, float]]:
        """Every part's articulations' joint values (m or rad), by part and articulation name."""
        return {
            name: {key: float(self.data.qpos[self.model.joint(art.joint).qposadr[0]]) for key, art in arts.items()}
            for name, part in self.scene.parts.items()
            if (arts := part.articulations)
        }

    def observe(self) -> dict[str, np.ndarray]:
        tcp = self.tcp_pose()
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, tcp[:3, :3].flatten())
        obs = {
            "joint_pos": self.data.qpos[self._arm_q].copy(),
            "joint_vel": self.data.qvel[self._arm_dof].copy(),
            "gripper": self.data.qpos[self._finger_q].copy(),
            "ee_pos": tcp[:3, 3].copy(),
            "ee_quat": quat,
            "base_pos": self.base_pos.copy(),  # where the frame of ee_pos is in the world (objects are in the world)
        }
        for name, pose in self.object_poses().items():
            obs[f"object/{name}"] = pose
        for camera in self.config.cameras:
            frame = self.render(camera)
            obs[f"{camera}/rgb"], obs[f"{camera}/depth"], obs[f"{camera}/segmentation"] = (
                frame.rgb,
                frame.depth,
                frame.segmentation,
            )
        return obs

    def render(self, camera: str) -> CameraFrame:
        if self._rig is None:
            self._rig = CameraRig(self.model, self.config.image_size, self.scene.geom_part_ids)
        return self._rig.render(self.data, camera)

    def goal_values(self) -> dict[str, bool]:
        return dict(zip(map(str, self.task.goal), self.goal.values(self.data), strict=True))

    def init_values(self) -> dict[str, bool]:
        return dict(zip(map(str, self.task.init), self.init.values(self.data), strict=True))

    def success(self) -> bool:
        return all(self.goal.values(self.data))

    # --- exact save / restore --------------------------------------------------------------
    def get_state(self) -> EnvState:
        size = mujoco.mj_stateSize(self.model, _STATE)
        state = np.empty(size)
        mujoco.mj_getState(self.model, self.data, state, _STATE)
        return EnvState(state, self.controller.joint_target.copy(), self.controller.finger_target)

    def set_state(self, state: EnvState) -> None:
        mujoco.mj_setState(self.model, self.data, state.mujoco, _STATE)
        mujoco.mj_forward(self.model, self.data)
        self.controller.joint_target = state.joint_target.copy()
        self.controller.finger_target = state.finger_target

    def close(self) -> None:
        """Release the renderer (from the thread that rendered: a GL context belongs to it); safe to call twice."""
        if self._rig is not None:
            self._rig.close()
            self._rig = None
