"""The Franka Panda: its constants, and its kinematics through PLACO.

PLACO solves one IK step in microseconds; the controller calls it at the policy rate
(ARCHITECTURE.md section 5). PLACO's model starts at q = 0, which is outside joint 4's limits,
so the solver is always seeded with the measured joints (or the home pose).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roboreel.replay.robots import panda as panda_description
from roboreel.replay.robots import use_ros_package_path

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
TCP_FRAME = "panda_hand_tcp"
HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
#: deoxys joint-impedance gains
KP = np.array([100.0, 100.0, 100.0, 100.0, 75.0, 150.0, 50.0])
KD = np.array([20.0, 20.0, 20.0, 20.0, 7.5, 15.0, 5.0])
EFFORT = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
VELOCITY = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
LOWER = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
UPPER = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
FINGER_OPEN = 0.04  # metres per finger
#: The "closed" finger target lies beyond the joint limit, so a grasped object is squeezed with the
#: gripper's full force (like the real hand's grasp command) rather than by a spring that weakens as it closes.
FINGER_SQUEEZE = -0.035


@dataclass
class IKSettings:
    dt: float = 0.05  # the policy period: velocity limits apply over it
    iterations: int = 3
    posture_weight: float = 1e-5  # only steers the null space: heavier weights cost millimetres
    orientation_weight: float = 1.0


class PandaKinematics:
    """PLACO model of the arm in the robot base frame: forward kinematics and IK steps."""

    def __init__(self, settings: IKSettings | None = None) -> None:
        import placo

        use_ros_package_path()
        self.settings = settings or IKSettings()
        self.robot = placo.RobotWrapper(str(panda_description().urdf), placo.Flags.ignore_collisions)
        self.solver = placo.KinematicsSolver(self.robot)
        self.solver.mask_fbase(True)
        self.solver.enable_joint_limits(True)
        self.solver.enable_velocity_limits(True)
        self.solver.dt = self.settings.dt
        self.set_joints(HOME)
        self.tcp_task = self.solver.add_frame_task(TCP_FRAME, self.tcp_pose())
        self.tcp_task.configure("tcp", "soft", 1.0, self.settings.orientation_weight)
        self.posture = self.solver.add_joints_task()
        self.posture.set_joints(dict(zip(ARM_JOINTS, HOME, strict=True)))
        self.posture.configure("posture", "soft", self.settings.posture_weight)

    def set_joints(self, q: np.ndarray) -> None:
        # Writing PLACO's state vector directly (7 floating-base coordinates, then the arm joints in URDF
        # order) costs a third of seven set_joint calls; this runs every policy step.
        self.robot.state.q[7:14] = q
        self.robot.update_kinematics()

    def joints(self) -> np.ndarray:
        return np.array(self.robot.state.q[7:14])

    def tcp_pose(self) -> np.ndarray:
        """4x4 pose of the TCP in the robot base frame, at the current joints."""
        return np.array(self.robot.get_T_world_frame(TCP_FRAME))

    def solve(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Joint targets that move the TCP from joints ``q`` toward the 4x4 ``target`` within one period."""
        self.set_joints(q)
        return self.solve_from_current(target)

    def solve_from_current(self, target: np.ndarray) -> np.ndarray:
        """As ``solve``, from the joints last set (saves setting them twice per step)."""
        self.tcp_task.T_world_frame = target
        for _ in range(self.settings.iterations):
            self.solver.solve(True)
            self.robot.update_kinematics()
        return self.joints()
