"""The Panda: PLACO and MuJoCo agree on its kinematics; IK reaches targets; the safety filter guards it."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from roboreel.control import panda
from roboreel.control.controller import JointImpedanceController
from roboreel.control.panda import PandaKinematics
from roboreel.control.safety import SafetyFilter, SafetyLimits
from roboreel.control.world.robot import RobotNames, add_panda, joint_addresses
from roboreel.schemas.command import Command

BASE = (-0.56, 0.0, 0.8)


@pytest.fixture(scope="module")
def robot_model():
    spec = mujoco.MjSpec()
    add_panda(spec, BASE)
    return spec.compile()


def test_placo_and_mujoco_forward_kinematics_agree(robot_model):
    data = mujoco.MjData(robot_model)
    names = RobotNames()
    qadr, _ = joint_addresses(robot_model, names.arm_joints)
    kin = PandaKinematics()
    tcp = robot_model.body(names.tcp_body).id
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(panda.LOWER, panda.UPPER)
        data.qpos[qadr] = q
        mujoco.mj_kinematics(robot_model, data)
        kin.set_joints(q)
        pose = kin.tcp_pose()
        np.testing.assert_allclose(pose[:3, 3] + np.array(BASE), data.xpos[tcp], atol=1e-9)
        np.testing.assert_allclose(pose[:3, :3], data.xmat[tcp].reshape(3, 3), atol=1e-9)


def test_ik_reaches_a_reachable_target():
    kin = PandaKinematics()
    kin.set_joints(panda.HOME)
    target = kin.tcp_pose()
    target[:3, 3] += [0.05, -0.08, -0.1]
    q = panda.HOME.copy()
    for _ in range(10):
        q = kin.solve(q, target)
    kin.set_joints(q)
    np.testing.assert_allclose(kin.tcp_pose()[:3, 3], target[:3, 3], atol=2e-3)  # posture regularisation pulls a little
    assert np.all(q >= panda.LOWER) and np.all(q <= panda.UPPER)


def test_nan_is_rejected_counted_and_never_applied():
    ctrl = JointImpedanceController()
    ctrl.reset(panda.HOME)
    before = ctrl.joint_target.copy()
    assert not ctrl.command(Command("ee_delta", np.array([np.nan, 0, 0, 0, 0, 0]), 0.0), panda.HOME)
    assert not ctrl.command(Command("joint_position", np.full(7, np.inf), 0.0), panda.HOME)
    assert ctrl.safety.report.rejected == 2
    np.testing.assert_array_equal(ctrl.joint_target, before)


def test_out_of_box_target_is_clamped():
    safety = SafetyFilter(SafetyLimits(workspace_max=(0.6, 0.3, 0.4)))
    ctrl = JointImpedanceController(safety)
    far = np.array([2.0, 1.0, 1.5, 1.0, 0.0, 0.0, 0.0])  # ee_pose far outside the box
    assert ctrl.command(Command("ee_pose", far, 0.0), panda.HOME)
    ctrl.kinematics.set_joints(ctrl.joint_target)
    reached = ctrl.kinematics.tcp_pose()[:3, 3]
    assert np.all(reached <= np.array([0.6, 0.3, 0.4]) + 0.06), "one IK step heads for the clamped target"
    assert safety.report.reasons["workspace box"] == 1
    big_step = np.array([0.5, 0, 0, 0, 0, 0.0])
    ctrl.command(Command("ee_delta", big_step, 0.0), panda.HOME)
    assert safety.report.reasons["translation step"] == 1


def test_joint_commands_obey_velocity_limits():
    ctrl = JointImpedanceController()
    far = panda.HOME + 1.0
    assert ctrl.command(Command("joint_position", far, 0.0), panda.HOME)
    step = ctrl.joint_target - panda.HOME
    np.testing.assert_allclose(np.abs(step), panda.VELOCITY * ctrl.kinematics.settings.dt)
    assert ctrl.safety.report.reasons["joint velocity"] == 1


def test_commands_are_validated():
    with pytest.raises(ValueError, match="unknown action space"):
        Command("twist", np.zeros(6), 0.0)
    with pytest.raises(ValueError, match="takes 6 values"):
        Command("ee_delta", np.zeros(3), 0.0)
