"""Where the robot descriptions live, and the one URDF rewrite MuJoCo needs.

example-robot-data installs its URDFs and meshes under ``site-packages/cmeel.prefix/share``;
URDFs refer to meshes as ``package://example-robot-data/...``. PLACO resolves those
through ``ROS_PACKAGE_PATH``; MuJoCo does not, and cannot read the ``.dae`` visual meshes,
so for MuJoCo the mesh paths are made relative to the collision-mesh folder and the
visual elements are dropped (the collision meshes are what is rendered).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from functools import cache
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

from roboreel.schemas.errors import RoboreelError


class RobotAssetError(RoboreelError, FileNotFoundError):
    """A robot description that cannot be found; says which package provides it."""


@cache
def share_dir() -> Path:
    """``cmeel.prefix/share`` of the installed example-robot-data."""
    try:
        share = Path(distribution("example-robot-data").locate_file("cmeel.prefix/share"))
    except PackageNotFoundError as exc:
        raise RobotAssetError("example-robot-data is not installed: pip install example-robot-data") from exc
    if not (share / "example-robot-data").is_dir():
        raise RobotAssetError(f"example-robot-data has no robots under {share}; reinstall example-robot-data")
    return share


def use_ros_package_path() -> None:
    """Point ``ROS_PACKAGE_PATH`` at the share folder so PLACO finds ``package://`` meshes."""
    share = str(share_dir())
    paths = [p for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    if share not in paths:
        os.environ["ROS_PACKAGE_PATH"] = os.pathsep.join([share, *paths])


@dataclass(frozen=True)
class RobotDescription:
    name: str
    urdf: Path
    collision_meshes: Path

    def mujoco_urdf(self) -> str:
        """The URDF text rewritten so ``mujoco.MjSpec.from_string`` loads it with its collision meshes."""
        text = self.urdf.read_text()
        text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
        text = re.sub(r"package://[^\"']*/([\w.-]+?)\.(?:dae|stl|obj)", r"\1.stl", text)
        compiler = (
            f'<mujoco><compiler meshdir="{self.collision_meshes}" balanceinertia="true" '
            'discardvisual="true" fusestatic="false"/></mujoco>'
        )
        return re.sub(r"(<robot\b[^>]*>)", r"\1" + compiler, text, count=1)


def panda() -> RobotDescription:
    robots = share_dir() / "example-robot-data" / "robots" / "panda_description"
    urdf = robots / "urdf" / "panda.urdf"
    if not urdf.exists():
        raise RobotAssetError(f"{urdf} is missing; reinstall example-robot-data")
    return RobotDescription("panda", urdf, robots / "meshes" / "collision")
