"""The robot an episode names (its ``robot`` field), as the description files it was recorded with.

example-robot-data installs its URDFs and meshes under ``site-packages/cmeel.prefix/share``;
URDFs refer to meshes as ``package://example-robot-data/...``, which PLACO and rerun's URDF
loader resolve through ``ROS_PACKAGE_PATH``.

Why here, in ``replay``: the view draws an episode's robot from these files and must not need
the simulator (ARCHITECTURE.md section 1: reading and viewing episodes import no MuJoCo, PLACO
or torch), while ``control``, above ``replay``, builds its simulated robot from the same files.
The lookup is plain path handling, so one copy serves both; what MuJoCo alone needs of a URDF
stays in ``control.world.robot``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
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


def panda() -> RobotDescription:
    robots = share_dir() / "example-robot-data" / "robots" / "panda_description"
    urdf = robots / "urdf" / "panda.urdf"
    if not urdf.exists():
        raise RobotAssetError(f"{urdf} is missing; reinstall example-robot-data")
    return RobotDescription("panda", urdf, robots / "meshes" / "collision")


#: Robot descriptions by the name episodes record (``EpisodeMetadata.robot``).
DESCRIPTIONS: dict[str, Callable[[], RobotDescription]] = {"panda": panda}
