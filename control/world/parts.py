"""What the object library hands the scene builder, the init sampler and the predicates.

Every object and fixture builder adds bodies to a MuJoCo ``MjSpec`` and returns a
``Part`` describing what it added, in names the rest of the system can look up in the
compiled model. Conventions, so all builders compose:

* the part's root body has its origin at the centre of the part's *bottom*, so placing
  it on a surface at height h means a body position with z = h;
* movable objects get one free joint named ``<name>_joint``; fixtures get none (they are
  mocap bodies, so a reset can move them and ``mj_getState`` captures where they are);
* every region is a box site named ``<name>_<region>`` (e.g. ``wooden_cabinet_1_top_region``,
  ``plate_1_top``), whose half sizes bound the region in the site's own frame;
* every articulation (drawer, door, knob, button) is one joint named ``<name>_<part>_joint``
  with the thresholds that make ``Open``/``Close``/``TurnOn``/``TurnOff`` true;
* geoms carry the part's body tree, so segmentation ids map back to the part.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

import mujoco
import numpy as np


@dataclass(frozen=True)
class Articulation:
    joint: str  # full MuJoCo joint name
    kind: Literal["drawer", "door", "knob", "button"]
    open_at: float  # Open / TurnOn hold when the joint value is >= this
    closed_at: float  # Close / TurnOff hold when the joint value is <= this
    handle_site: str = ""  # where a gripper grasps or pushes it
    handle_standoff: float = 0.05  # m from the handle's centre back to the surface it is mounted on


@dataclass(frozen=True)
class Part:
    name: str  # instance name, e.g. "plate_1"
    category: str  # library shape or fixture kind, e.g. "plate", "cabinet"
    body: str  # root body name
    movable: bool  # has a free joint
    footprint: float  # radius (m) of the xy disc that must not overlap other parts at layout
    height: float  # overall height (m)
    top_site: str  # a box site on the part's top surface: what On(x, part) means
    regions: dict[str, str] = field(default_factory=dict)  # region local name -> site name
    articulations: dict[str, Articulation] = field(default_factory=dict)  # region/part name -> articulation
    grasp_sites: dict[str, str] = field(default_factory=dict)  # hints for scripted experts
    extra: dict[str, float] = field(default_factory=dict)  # builder-specific numbers (e.g. grasp width)
    #: The base of a box-shaped part (every fixture, cartons, books, baskets; a pan with its handle), as
    #: (x_min, y_min, x_max, y_max) in its own frame: the disc around a cabinet or a cookie box reaches where the
    #: box is not, and would keep neighbours further off than LIBERO's scenes put them. None: the part is round,
    #: its ``footprint`` disc is its base.
    outline: tuple[float, float, float, float] | None = None


def outline_distance(offset: np.ndarray, yaw: float, outline: tuple[float, float, float, float]) -> float:
    """How far a point ``offset`` (xy, world axes) from a part's origin lies from the part's ``outline`` turned by
    ``yaw`` (0 inside)."""
    c, s = np.cos(yaw), np.sin(yaw)
    x, y = c * offset[0] + s * offset[1], -s * offset[0] + c * offset[1]
    x0, y0, x1, y1 = outline
    return float(np.hypot(max(x0 - x, 0.0, x - x1), max(y0 - y, 0.0, y - y1)))


class PartBuilder(Protocol):
    def __call__(
        self, spec: mujoco.MjSpec, name: str, pos: tuple[float, float, float], yaw: float, rgba: tuple | None = None
    ) -> Part:
        """Add the part to ``spec.worldbody`` at ``pos`` (bottom centre) rotated by ``yaw``; return what was added."""
        ...
