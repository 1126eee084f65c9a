"""Control benchmark: our PLACO IK step against bare PLACO and mink, and the full loop's real-time factor.

Run ``python benchmarks/control.py`` (about a minute on a 2-core machine) or
``python benchmarks/control.py --quick`` (under 30 s, used by a smoke test).

What is measured, and why
-------------------------
roboreel turns every task-space action into joint targets with one PLACO IK step at the
policy rate (20 Hz), then tracks those targets with joint-impedance torques at the physics
rate (500 Hz). Data collection and evaluation run that loop thousands of times, so neither
the wrapper around PLACO nor the loop around MuJoCo may cost much. Every number here is
ours *against a baseline measured in the same run*:

* IK step, in microseconds per policy step, on one sequence of Panda TCP targets (a seeded
  random walk around the home pose: 1 cm and 0.05 rad per step, inside a box well within the
  safety workspace, tilt kept under 0.35 rad), from the same starting joints (``panda.HOME``),
  each method taking one policy step per target and starting the next one from its result:

  - ours: ``JointImpedanceController.command(Command("ee_pose", ...), q)`` then
    ``q = ctrl.joint_target``; this includes building the command, the safety filter
    (finite check, workspace clamp, joint clamp), forward kinematics of the measured joints,
    the quaternion to matrix conversion and ``IKSettings.iterations`` (3) PLACO iterations;
  - bare PLACO: the same PLACO problem as ``control/panda.py`` (ignore_collisions, masked
    floating base, joint and velocity limits, dt 0.05, a soft frame task on
    ``panda_hand_tcp`` with weights 1 / 1, a soft joints posture task with ``IKSettings.posture_weight``),
    given the 4x4 target (PLACO's own format, converted before timing) and doing the same
    3 ``solve(True)`` + ``update_kinematics()`` iterations, reading the arm joints back; the
    robot state simply carries over from the previous step (nothing is re-seeded);
  - mink: its documented differential IK on a MuJoCo Panda built by ``add_panda``
    (``Configuration``, ``FrameTask`` on the TCP body, ``PostureTask``,
    ``ConfigurationLimit`` and ``VelocityLimit`` with the same velocities, the finger DoFs
    held by a ``DofFreezingTask`` equality constraint, ``solve_ik`` with daqp, then
    ``integrate_inplace``), 3 iterations per target too, target given as mink's native
    wxyz_xyz. mink squares its task costs and PLACO does not, so the costs are the square
    roots of PLACO's weights (frame 1 / 1, posture sqrt of ``IKSettings.posture_weight``). The gripper's joint
    equalities are removed from this IK-only model: it needs none, and with them mink
    would assemble MuJoCo's constraint rows on every update.

  Each method runs the whole sequence ``repeats`` times, in rotating order; the repeat with
  the lowest mean is reported (mean and p95 of its per-step times). So that a method doing
  no work cannot look fast, every reached configuration is checked afterwards with MuJoCo's
  forward kinematics (the same evaluator for all three): mean and p95 position error (mm)
  and mean orientation error (degrees) between the reached TCP and its target.
  Target: ours/bare PLACO <= 2x.

* Real-time factor of the full loop, ``PandaEnv(get_task("pick_place_cube"))`` with the
  default ``EnvConfig`` (20 Hz policy, 500 Hz physics, no cameras), after ``reset(0)``:
  ``env.step(Command("ee_delta", ...))`` with small seeded random deltas (pulled back
  toward the home pose so the arm stays in the workspace) and a gripper that toggles every
  2 s. RTF = simulated seconds (steps / 20) / wall seconds spent inside ``env.step`` (the
  command generation between steps is not timed). The baselines on the same model and the
  same states: bare MuJoCo (``mj_step`` only, 25 per policy step, replaying the env's states
  with its servo targets held: the impedance law runs in MuJoCo's actuators), so the cost of
  IK, safety filter and observation is visible. Target: RTF >= 20x.

* Reset of a LIBERO kitchen scene (``libero_90/KITCHEN_SCENE3_turn_on_the_stove``, from the ``libero``
  package's file): ours, ``PandaEnv(get_task(name))`` + ``reset(0)`` (the scene composed and compiled from the
  task, the layout sampled, 0.3 s settled), and a ``reset(seed)`` alone on the built env, against the floor:
  ``mujoco.MjModel.from_xml_string`` + ``MjData`` + ``mj_forward`` on the same compiled XML. Best of the repeats.
  No target: it says what a task's first reset costs beyond loading its model.

The exit code is 0 whatever the results (this is a report) unless something fails.
"""

from __future__ import annotations

import argparse
import gc
import os
import platform
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata as importlib_metadata

import mujoco
import numpy as np
import placo
from report import pass_mark, version
from rich.console import Console
from rich.table import Table

from roboreel.control import panda
from roboreel.control.controller import JointImpedanceController, rotvec_to_matrix
from roboreel.control.panda import IKSettings
from roboreel.control.world.robot import RobotNames, add_panda
from roboreel.replay import robots
from roboreel.schemas.command import Command

SEED = 20240601
STEP_TRANSLATION = 0.01  # metres per target
STEP_ROTATION = 0.05  # radians per target
MAX_TILT = 0.35  # radians from the home orientation
# Targets stay in this box (robot base frame), well inside SafetyLimits' workspace (0.15..0.95, -0.6..0.6, 0..0.75).
BOX_MIN = np.array([0.25, -0.25, 0.25])
BOX_MAX = np.array([0.55, 0.25, 0.60])
# The baselines solve exactly the problem our controller solves.
IK_ITERATIONS = IKSettings().iterations
IK_DT = IKSettings().dt
POSTURE_WEIGHT = IKSettings().posture_weight
ORIENTATION_WEIGHT = IKSettings().orientation_weight
MINK_SOLVERS = ("daqp", "quadprog", "osqp", "proxqp")

CONTROL_HZ = 20.0
DELTA_TRANSLATION = 0.004  # metres, standard deviation per axis of the random ee_delta
DELTA_ROTATION = 0.02  # radians, standard deviation per axis
PULL_BACK = 0.05  # fraction of the offset from home removed per step
GRIPPER_PERIOD = 40  # policy steps between gripper toggles (2 s)

IK_TARGET = 2.0  # ours / bare PLACO, at most
RTF_TARGET = 20.0  # at least


@dataclass(frozen=True)
class Sizes:
    targets: int
    ik_repeats: int
    env_steps: int
    env_repeats: int


FULL = Sizes(targets=2000, ik_repeats=5, env_steps=2000, env_repeats=3)
QUICK = Sizes(targets=300, ik_repeats=2, env_steps=200, env_repeats=1)


class BenchmarkError(RuntimeError):
    """A measurement produced a wrong result (non-finite joints, a method that did not track)."""


# --- targets ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Targets:
    """One target sequence in each method's native format."""

    position: np.ndarray  # (n, 3) metres, robot base frame
    rotation: np.ndarray  # (n, 3, 3)
    pose7: np.ndarray  # (n, 7) x, y, z, qw, qx, qy, qz (our ee_pose action)
    matrix: np.ndarray  # (n, 4, 4) PLACO's format
    wxyz_xyz: np.ndarray  # (n, 7) mink's SE3 format

    def __len__(self) -> int:
        return len(self.position)


def home_tcp() -> np.ndarray:
    """4x4 TCP pose at ``panda.HOME``, from PLACO."""
    from roboreel.control.panda import PandaKinematics

    kin = PandaKinematics()
    kin.set_joints(panda.HOME)
    return kin.tcp_pose()


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.standard_normal(3)
    return v / np.linalg.norm(v)


def make_targets(n: int, home: np.ndarray, rng: np.random.Generator) -> Targets:
    """A random walk of fixed-size steps from the home TCP pose, reflected at the box, tilt bounded."""
    position = np.empty((n, 3))
    rotation = np.empty((n, 3, 3))
    p = home[:3, 3].copy()
    r = np.zeros(3)  # rotation vector of the offset from the home orientation (world frame)
    for i in range(n):
        p = p + STEP_TRANSLATION * _unit(rng)
        p = np.where(p > BOX_MAX, 2 * BOX_MAX - p, p)
        p = np.where(p < BOX_MIN, 2 * BOX_MIN - p, p)
        r = r + STEP_ROTATION * _unit(rng)
        tilt = float(np.linalg.norm(r))
        if tilt > MAX_TILT:
            r = r * (MAX_TILT / tilt)
        position[i] = p
        rotation[i] = rotvec_to_matrix(r) @ home[:3, :3]
    quat = np.empty((n, 4))
    for i in range(n):
        mujoco.mju_mat2Quat(quat[i], rotation[i].flatten())
    matrix = np.tile(np.eye(4), (n, 1, 1))
    matrix[:, :3, :3] = rotation
    matrix[:, :3, 3] = position
    return Targets(
        position=position,
        rotation=rotation,
        pose7=np.concatenate([position, quat], axis=1),
        matrix=matrix,
        wxyz_xyz=np.concatenate([quat, position], axis=1),
    )


# --- IK methods --------------------------------------------------------------------------------
StepFn = Callable[[int], np.ndarray]


def ours_step(targets: Targets) -> StepFn:
    ctrl = JointImpedanceController()
    ctrl.reset(panda.HOME)
    command = ctrl.command
    pose7 = targets.pose7
    q = panda.HOME.copy()

    def step(i: int) -> np.ndarray:
        nonlocal q
        command(Command("ee_pose", pose7[i], gripper=0.0), q)
        q = ctrl.joint_target
        return q

    return step


def bare_placo_step(targets: Targets) -> StepFn:
    robots.use_ros_package_path()
    robot = placo.RobotWrapper(str(robots.panda().urdf), placo.Flags.ignore_collisions)
    names = list(robot.joint_names())
    if tuple(names[:7]) != panda.ARM_JOINTS:
        raise BenchmarkError(f"unexpected PLACO joint order {names}")
    solver = placo.KinematicsSolver(robot)
    solver.mask_fbase(True)
    solver.enable_joint_limits(True)
    solver.enable_velocity_limits(True)
    solver.dt = IK_DT
    for name, value in zip(panda.ARM_JOINTS, panda.HOME, strict=True):
        robot.set_joint(name, float(value))
    robot.update_kinematics()
    tcp = solver.add_frame_task(panda.TCP_FRAME, np.array(robot.get_T_world_frame(panda.TCP_FRAME)))
    tcp.configure("tcp", "soft", 1.0, ORIENTATION_WEIGHT)
    posture = solver.add_joints_task()
    posture.set_joints(dict(zip(panda.ARM_JOINTS, panda.HOME, strict=True)))
    posture.configure("posture", "soft", POSTURE_WEIGHT)
    matrix = targets.matrix
    solve, update = solver.solve, robot.update_kinematics
    arm = slice(7, 14)  # after the 7 floating-base coordinates

    def step(i: int) -> np.ndarray:
        tcp.T_world_frame = matrix[i]
        for _ in range(IK_ITERATIONS):
            solve(True)
            update()
        return robot.state.q[arm]

    return step


def ik_model() -> mujoco.MjModel:
    """The Panda of ``add_panda`` at the origin, without its gripper equalities (IK needs none)."""
    spec = mujoco.MjSpec()
    add_panda(spec, (0.0, 0.0, 0.0))
    for equality in list(spec.equalities):
        spec.delete(equality)
    return spec.compile()


def mink_solver() -> str | None:
    """The first QP solver mink's backend (qpsolvers) has, or None without mink."""
    try:
        import qpsolvers
    except ImportError:
        return None
    return next((s for s in MINK_SOLVERS if s in qpsolvers.available_solvers), None)


def mink_step(targets: Targets, solver_name: str) -> StepFn:
    import mink

    model = ik_model()
    names = RobotNames()
    arm_q = np.array([model.joint(j).qposadr[0] for j in names.arm_joints])
    finger_q = np.array([model.joint(j).qposadr[0] for j in names.finger_joints])
    finger_dofs = [int(model.joint(j).dofadr[0]) for j in names.finger_joints]
    q0 = model.qpos0.copy()
    q0[arm_q] = panda.HOME
    q0[finger_q] = panda.FINGER_OPEN / 2  # mid-range: the fingers are frozen anyway
    configuration = mink.Configuration(model, q0)
    frame = mink.FrameTask(names.tcp_body, "body", position_cost=1.0, orientation_cost=np.sqrt(ORIENTATION_WEIGHT))
    cost = np.zeros(model.nv)
    cost[[int(model.joint(j).dofadr[0]) for j in names.arm_joints]] = np.sqrt(POSTURE_WEIGHT)
    posture = mink.PostureTask(model, cost=cost)
    posture.set_target(q0)
    tasks = [frame, posture]
    limits = [
        mink.ConfigurationLimit(model),
        mink.VelocityLimit(model, dict(zip(names.arm_joints, panda.VELOCITY, strict=True))),
    ]
    constraints = [mink.DofFreezingTask(model, dof_indices=finger_dofs)]
    wxyz_xyz = targets.wxyz_xyz
    solve_ik, integrate, se3 = mink.solve_ik, configuration.integrate_inplace, mink.SE3

    def step(i: int) -> np.ndarray:
        frame.set_target(se3(wxyz_xyz[i]))
        for _ in range(IK_ITERATIONS):
            v = solve_ik(configuration, tasks, IK_DT, solver_name, limits=limits, constraints=constraints)
            integrate(v, IK_DT)
        return configuration.q[arm_q]

    return step


# --- IK measurement ----------------------------------------------------------------------------
@dataclass
class IkResult:
    method: str
    note: str = ""
    step_us: np.ndarray | None = None  # per step, best repeat
    position_mm: np.ndarray | None = None
    rotation_deg: np.ndarray | None = None

    @property
    def ran(self) -> bool:
        return self.step_us is not None

    @property
    def mean_us(self) -> float:
        assert self.step_us is not None
        return float(self.step_us.mean())


def run_sequence(step: StepFn, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-step nanoseconds and reached arm joints for targets 0..n-1."""
    times = np.empty(n, dtype=np.int64)
    joints = np.empty((n, 7))
    clock = time.perf_counter_ns
    gc.collect()
    gc.disable()
    try:
        for i in range(n):
            start = clock()
            q = step(i)
            times[i] = clock() - start
            joints[i] = q
    finally:
        gc.enable()
    return times, joints


def tracking_errors(joints: np.ndarray, targets: Targets) -> tuple[np.ndarray, np.ndarray]:
    """Position (mm) and orientation (deg) error of the reached TCP, by MuJoCo's forward kinematics."""
    model = ik_model()
    data = mujoco.MjData(model)
    names = RobotNames()
    arm_q = np.array([model.joint(j).qposadr[0] for j in names.arm_joints])
    tcp = model.body(names.tcp_body).id
    pos = np.empty(len(joints))
    rot = np.empty(len(joints))
    for i, q in enumerate(joints):
        data.qpos[arm_q] = q
        mujoco.mj_kinematics(model, data)
        pos[i] = np.linalg.norm(data.xpos[tcp] - targets.position[i]) * 1e3
        cos = (np.trace(data.xmat[tcp].reshape(3, 3).T @ targets.rotation[i]) - 1.0) / 2.0
        rot[i] = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return pos, rot


def bench_ik(targets: Targets, repeats: int, console: Console) -> list[IkResult]:
    solver = mink_solver()
    factories: list[tuple[IkResult, Callable[[], StepFn]]] = [
        (IkResult("ours (JointImpedanceController)"), lambda: ours_step(targets)),
        (IkResult("bare PLACO"), lambda: bare_placo_step(targets)),
    ]
    mink_row = IkResult("mink")
    try:
        mink_version = importlib_metadata.version("mink")
        import mink  # noqa: F401
    except (ImportError, importlib_metadata.PackageNotFoundError):
        mink_row.note = "not installed"
    else:
        if solver is None:
            mink_row.note = f"no QP solver ({', '.join(MINK_SOLVERS)})"
        else:
            mink_row.method = f"mink {mink_version} ({solver})"
            assert solver is not None
            factories.append((mink_row, lambda: mink_step(targets, solver)))
    n = len(targets)
    best: dict[str, np.ndarray] = {}
    reached: dict[str, np.ndarray] = {}
    for rep in range(repeats):
        shift = rep % len(factories)
        for result, make in factories[shift:] + factories[:shift]:
            step = make()  # fresh solver and starting joints each repeat, outside the timed loop
            times, joints = run_sequence(step, n)
            if not np.all(np.isfinite(joints)):
                raise BenchmarkError(f"{result.method}: non-finite joints")
            if result.method not in best or times.mean() < best[result.method].mean():
                best[result.method] = times
            if result.method in reached and not np.allclose(reached[result.method], joints, atol=1e-9):
                raise BenchmarkError(f"{result.method}: the repeats reached different joints")
            reached[result.method] = joints
        console.print(f"  IK repeat {rep + 1}/{repeats} done", highlight=False)
    for result, _ in factories:
        result.step_us = best[result.method] / 1e3
        result.position_mm, result.rotation_deg = tracking_errors(reached[result.method], targets)
    return [r for r, _ in factories[:2]] + [mink_row]


def ik_table(results: list[IkResult], n: int, repeats: int) -> Table:
    ours = results[0]
    table = Table(
        title=f"IK: one policy step per target ({n:,} targets, {IK_ITERATIONS} iterations each), "
        f"best of {repeats} by mean",
        title_justify="left",
    )
    table.add_column("method")
    for name in ("mean us", "p95 us", "max us", "mean / ours", "pos err mean mm", "pos err p95 mm", "rot err mean deg"):
        table.add_column(name, justify="right")
    for r in results:
        if not r.ran:
            table.add_row(r.method, r.note, "", "", "", "", "", "")
            continue
        assert r.step_us is not None and r.position_mm is not None and r.rotation_deg is not None
        table.add_row(
            r.method,
            f"{r.mean_us:,.1f}",
            f"{np.percentile(r.step_us, 95):,.1f}",
            f"{r.step_us.max():,.0f}",
            "1.00x" if r is ours else f"{r.mean_us / ours.mean_us:.2f}x",
            f"{r.position_mm.mean():.2f}",
            f"{np.percentile(r.position_mm, 95):.2f}",
            f"{r.rotation_deg.mean():.2f}",
        )
    return table


# --- full loop -------------------------------------------------------------------------------
def rotvec(matrix: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix (angles below pi)."""
    cos = np.clip((np.trace(matrix) - 1.0) / 2.0, -1.0, 1.0)
    angle = float(np.arccos(cos))
    axis = np.array([matrix[2, 1] - matrix[1, 2], matrix[0, 2] - matrix[2, 0], matrix[1, 0] - matrix[0, 1]])
    if angle < 1e-9:
        return axis / 2.0
    return axis * (angle / (2.0 * np.sin(angle)))


@dataclass
class LoopResult:
    label: str
    steps: int
    wall_s: float
    detail: str = ""

    @property
    def rtf(self) -> float:
        return self.steps / CONTROL_HZ / self.wall_s

    @property
    def ms_per_step(self) -> float:
        return self.wall_s / self.steps * 1e3


def bench_loop(sizes: Sizes) -> tuple[list[LoopResult], str]:
    from roboreel.control.env import PandaEnv
    from roboreel.control.tasks.registry import get_task

    env = PandaEnv(get_task("pick_place_cube"))
    model, n, substeps = env.model, sizes.env_steps, env.substeps
    tcp_id = model.body(env.scene.robot.tcp_body).id
    bare_data = mujoco.MjData(model)
    kind = mujoco.mjtState.mjSTATE_INTEGRATION
    clock, step, set_state = time.perf_counter, mujoco.mj_step, mujoco.mj_setState
    env_best = bare_best = float("inf")
    accepted = 0
    bare_dev_mm = 0.0
    for rep in range(sizes.env_repeats):
        rng = np.random.default_rng(SEED + rep)
        noise = rng.standard_normal((n, 6)) * np.r_[[DELTA_TRANSLATION] * 3, [DELTA_ROTATION] * 3]
        obs = env.reset(0)
        home = env.tcp_pose()
        states = [env.get_state()]  # states[i]: before policy step i, states[i + 1]: after it
        reached = np.empty((n, 3))  # TCP in the world after each step
        wall = 0.0
        accepted = 0
        gc.collect()
        gc.disable()
        try:
            for i in range(n):
                tcp = env.tcp_pose()
                delta = noise[i].copy()
                delta[:3] += PULL_BACK * (home[:3, 3] - tcp[:3, 3])
                delta[3:] += PULL_BACK * rotvec(home[:3, :3] @ tcp[:3, :3].T)
                gripper = 1.0 if (i // GRIPPER_PERIOD) % 2 else -1.0
                cmd = Command("ee_delta", delta, gripper)
                start = clock()
                obs, info = env.step(cmd)
                wall += clock() - start
                accepted += bool(info["accepted"])
                states.append(env.get_state())
                reached[i] = env.data.xpos[tcp_id]
        finally:
            gc.enable()
        if not np.all(np.isfinite(obs["joint_pos"])):
            raise BenchmarkError("PandaEnv: non-finite joints")
        env_best = min(env_best, wall)

        # Bare MuJoCo on the same trajectory: each policy step starts from the env's state (controls
        # included: the torques of its last substep), then 25 mj_step with those controls held.
        wall = 0.0
        deviation = np.empty(n)
        gc.collect()
        gc.disable()
        try:
            for i in range(n):
                set_state(model, bare_data, states[i].mujoco, kind)
                start = clock()
                for _ in range(substeps):
                    step(model, bare_data)
                wall += clock() - start
                mujoco.mj_kinematics(model, bare_data)
                deviation[i] = np.linalg.norm(bare_data.xpos[tcp_id] - reached[i])
        finally:
            gc.enable()
        if not np.all(np.isfinite(bare_data.qpos)):
            raise BenchmarkError("bare MuJoCo: non-finite state")
        bare_best = min(bare_best, wall)
        bare_dev_mm = float(deviation.mean() * 1e3)

    results = [
        LoopResult("PandaEnv.step (IK, safety, servos, observe)", n, env_best, f"{accepted}/{n} commands accepted")
    ]
    results.append(
        LoopResult(
            f"bare MuJoCo ({substeps} x mj_step, controls held)",
            n,
            bare_best,
            f"TCP {bare_dev_mm:.2f} mm from the env's (mean)",
        )
    )
    scene = (
        f"scene: {model.nbody} bodies, {model.ngeom} geoms, {model.nu} actuators, "
        f"timestep {model.opt.timestep * 1e3:g} ms, {substeps} substeps per policy step"
    )
    env.close()
    return results, scene


def loop_table(results: list[LoopResult], repeats: int) -> Table:
    env = results[0]
    table = Table(
        title=f"Full loop at {CONTROL_HZ:g} Hz policy, no rendering ({env.steps:,} policy steps = "
        f"{env.steps / CONTROL_HZ:g} s simulated), best of {repeats}",
        title_justify="left",
    )
    table.add_column("loop")
    for name in ("wall s", "ms / policy step", "real-time factor", "vs PandaEnv.step"):
        table.add_column(name, justify="right")
    table.add_column("note")
    for r in results:
        style = "green" if r is not env or r.rtf >= RTF_TARGET else "red"
        table.add_row(
            r.label,
            f"{r.wall_s:.2f}",
            f"{r.ms_per_step:.3f}",
            f"[{style}]{r.rtf:,.1f}x[/{style}]",
            "1.00x" if r is env else f"{env.wall_s / r.wall_s:.2f}x faster",
            r.detail,
        )
    return table


# --- report ----------------------------------------------------------------------------------


LIBERO_SCENE = "libero_90/KITCHEN_SCENE3_turn_on_the_stove"


def bench_libero_reset(repeats: int) -> str:
    """One line: a LIBERO kitchen scene built and reset by us, against compiling its XML + ``mj_forward``."""
    from roboreel.control.env import PandaEnv
    from roboreel.control.tasks.registry import get_task
    from roboreel.control.tasks.spec import TaskSpecError
    from roboreel.control.world.scene import build_scene

    try:
        task = get_task(LIBERO_SCENE)
    except TaskSpecError as error:
        return f"LIBERO scene reset: not measured ({error})"
    build, reset, env_ms, floor = [], [], [], []
    for repeat in range(repeats):
        start = time.perf_counter()
        xml = build_scene(task).xml
        build.append(time.perf_counter() - start)
        start = time.perf_counter()
        env = PandaEnv(task)
        env_ms.append(time.perf_counter() - start)
        start = time.perf_counter()
        env.reset(repeat)
        reset.append(time.perf_counter() - start)
        env.close()
        start = time.perf_counter()
        model = mujoco.MjModel.from_xml_string(xml)
        mujoco.mj_forward(model, mujoco.MjData(model))
        floor.append(time.perf_counter() - start)
    build_ms, reset_ms, floor_ms = 1e3 * min(build), 1e3 * min(reset), 1e3 * min(floor)
    return (
        f"LIBERO scene reset ({LIBERO_SCENE}): ours build_scene {build_ms:.1f} ms + reset(seed) {reset_ms:.1f} ms "
        f"(layout, 0.3 s settle) = {build_ms + reset_ms:.1f} ms, floor MjModel.from_xml_string + mj_forward on the "
        f"same XML {floor_ms:.1f} ms: ours / floor {(build_ms + reset_ms) / floor_ms:.1f}x; PandaEnv(task) "
        f"{1e3 * min(env_ms):.0f} ms, once per env (PLACO's Panda)"
    )


def run(sizes: Sizes, console: Console) -> None:
    console.print(
        f"python {platform.python_version()}, placo {version('placo')}, mujoco {version('mujoco')}, "
        f"mink {version('mink')}, qpsolvers {version('qpsolvers')}, numpy {version('numpy')}, "
        f"{os.cpu_count()} CPUs",
        highlight=False,
    )
    home = home_tcp()
    targets = make_targets(sizes.targets, home, np.random.default_rng(SEED))
    spread = targets.position.max(axis=0) - targets.position.min(axis=0)
    console.print(
        f"targets: {len(targets):,} from the home TCP {np.round(home[:3, 3], 3).tolist()} m, "
        f"steps of {STEP_TRANSLATION * 100:g} cm and {STEP_ROTATION:g} rad, spanning "
        f"{np.round(spread * 100, 1).tolist()} cm, tilt <= {MAX_TILT:g} rad",
        highlight=False,
    )
    start = time.perf_counter()
    ik = bench_ik(targets, sizes.ik_repeats, console)
    console.print(f"  IK measured in {time.perf_counter() - start:.1f} s", highlight=False)
    console.print()
    console.print(ik_table(ik, len(targets), sizes.ik_repeats))
    console.print(
        "ours: Command + JointImpedanceController.command (safety filter, FK of the measured joints, PLACO) + "
        "joint_target; bare PLACO: frame target set + 3 x (solve + update_kinematics) + joints read back; "
        "mink: SE3 target + 3 x (solve_ik + integrate_inplace) + joints read back. Errors: MuJoCo FK of each "
        "reached configuration against its target, the same evaluator for every method.",
        highlight=False,
    )

    ratios = f"ratios of mean step times: ours / bare PLACO {ik[0].mean_us / ik[1].mean_us:.2f}x"
    ratios += f", mink / ours {ik[2].mean_us / ik[0].mean_us:.2f}x" if ik[2].ran else f", mink {ik[2].note}"
    console.print(ratios, highlight=False)

    start = time.perf_counter()
    loop, scene = bench_loop(sizes)
    console.print(f"\n  full loop measured in {time.perf_counter() - start:.1f} s; {scene}", highlight=False)
    console.print()
    console.print(loop_table(loop, sizes.env_repeats))
    env = loop[0]
    ours_ik = ik[0]
    split = f"{env.ms_per_step:.2f} ms per policy step"
    if len(loop) == 3:
        physics, bare = loop[1], loop[2]
        command_ms = ours_ik.mean_us / 1e3
        split += (
            f" = MuJoCo {bare.ms_per_step:.2f} + torque law in Python {physics.ms_per_step - bare.ms_per_step:.2f} "
            f"+ command, observation and predicates {env.ms_per_step - physics.ms_per_step:.2f} (of which an "
            f"ee_pose IK command costs about {command_ms:.2f} in the IK table)"
        )
    console.print(
        f"{split}. RTF = simulated seconds / wall seconds inside env.step (or inside the substeps for the "
        "baselines, which replay the env's recorded states, restored before each policy step, untimed).",
        highlight=False,
    )

    console.print(bench_libero_reset(sizes.env_repeats + 2), highlight=False)

    console.print("\n[bold]Targets[/bold]")
    bare_ik = ik[1]
    ratio = ours_ik.mean_us / bare_ik.mean_us
    console.print(f"IK step ours/bare {ratio:.2f}x <= {IK_TARGET:g}x: {pass_mark(ratio <= IK_TARGET)}", highlight=False)
    console.print(
        f"real-time factor {env.rtf:.1f}x >= {RTF_TARGET:g}x: {pass_mark(env.rtf >= RTF_TARGET)}", highlight=False
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--quick", action="store_true", help="fewer targets, steps and repeats (< 30 s)")
    args = parser.parse_args(argv)
    sizes = QUICK if args.quick else FULL
    console = Console(width=max(shutil.get_terminal_size((150, 24)).columns, 150))
    start = time.perf_counter()
    run(sizes, console)
    console.print(f"total {time.perf_counter() - start:.0f} s", highlight=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
