"""Observations derived from two recorded streams, computed the same way from an episode and from the live robot.

``objects_rel``: each object's position relative to the TCP, in the world's axes (objects
sorted by name, x, y, z each). robomimic's low-dimensional observations carry the same
(``gripper_to_cube_pos``): where the object is from the hand generalises across placements
far better than the two absolute positions a policy would have to subtract itself. The TCP
pose is recorded in the robot's base frame and the objects in the world, so the base's pose
(``<robot>/tf``, world -> base) brings the TCP into the world first.
"""

from __future__ import annotations

import numpy as np

#: Values per object in the ``objects`` observation: x, y, z, qw, qx, qy, qz.
POSE_VALUES = 7


def objects_relative(objects: np.ndarray, tcp_in_base: np.ndarray, base_in_world: np.ndarray) -> np.ndarray:
    """(n, 3k) from ``objects`` rows (n, 7k, world), TCP positions (n, 3, base frame) and the 4x4 base pose."""
    objects = np.asarray(objects, dtype=np.float64)
    positions = objects.reshape(len(objects), -1, POSE_VALUES)[:, :, :3]
    tcp = np.asarray(tcp_in_base, dtype=np.float64) @ base_in_world[:3, :3].T + base_in_world[:3, 3]
    return (positions - tcp[:, None, :]).reshape(len(objects), -1).astype(np.float32)


def live_low_dim(observation: dict[str, np.ndarray], key: str) -> np.ndarray:
    """The low-dimensional observation ``key`` from the live robot (``PandaEnv.observe()``), as alignment makes
    it from an episode's messages."""
    if key not in ("objects", "objects_rel"):
        return np.asarray(observation[key], dtype=np.float64)
    objects = np.concatenate([observation[k] for k in sorted(observation) if k.startswith("object/")])
    if key == "objects":
        return objects
    base = np.eye(4)
    base[:3, 3] = observation["base_pos"]  # the base is not rotated in the world (control/env.py)
    return objects_relative(objects[None], observation["ee_pos"][None], base)[0]
