"""Where and how the TCP takes a plan's target: at the height the video's hand held it, its fingers closing across
the target where it is narrowest.

The hand node says where the hand touched the target, not which way its fingers closed (a human
hand has no such axis), and the target's centre is not where to close on it: a mug's handle pulls
its cloud's centre off its body, and fingers closing along the handle strike it and flick the mug
away. So the fingers close along the horizontal direction across which the target's cloud, as the
robot's cameras see it now, is narrowest (a cube's face, a mug's body across its handle), centred on
that extent, and where both open fingers have room to come down beside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roboreel.schemas import codec
from roboreel.schemas.messages import ObjectGraph

from .steps import cloud_of

#: directions tried across the target (over half a turn: a closing axis has no sign)
DIRECTIONS = 36
#: the share of the cloud's points left out at each end of an extent: a few stray points from a mask's edge
STRAY = 0.02
#: points fewer than this say too little of a target's shape to turn the fingers by
FEWEST = 20
#: the quantile of a cloud's heights taken as its top: a colour mask's edge takes in a few of the hand's pixels,
#: 3 cm above a cube
TOP = 0.9
#: m: where an open finger comes down, from the grasp's middle (the Panda's fingers open 4 cm each, a pad beyond)
FINGER_REACH = 0.05
#: m: the room a finger needs round where it comes down
FINGER_ROOM = 0.02
#: m: the widest a target can be where the fingers close across it (the Panda's open 8 cm, less the aim's error)
WIDEST = 0.07


@dataclass(frozen=True)
class Across:
    direction: np.ndarray  # (2,) unit, horizontal: the fingers close along it
    width: float  # m: the target's extent along it
    middle: float  # m: the middle of that extent, along ``direction`` from the origin


def grasp_point(graph: ObjectGraph, target: str) -> np.ndarray:
    """Where, in the plan's coordinates, the TCP holds the target: above its centre, at the height of the hand's
    contact with it (its cloud's top less a finger's depth without one)."""
    cloud = cloud_of(graph, target)
    contacts = codec.array(graph.hand.contacts)
    top = float(np.quantile(cloud[:, 2], TOP))
    height = float(np.median(contacts[:, 2])) if len(contacts) else top - 0.02
    centre = cloud.mean(axis=0)
    return np.array([centre[0], centre[1], min(height, top - 0.01)])


def narrowest(cloud: np.ndarray, obstacles: np.ndarray | None = None, height: float = -np.inf) -> Across | None:
    """The horizontal direction across which ``cloud`` (N, 3), z up, is narrowest, of those where the open fingers
    have room: no point of ``obstacles`` (M, 3: the other objects) above ``height`` (the fingertips' at the grasp)
    where either finger comes down (a box beside a tall carton: one finger landed on the carton), and the open
    fingers span it (``WIDEST``: a box's length with room beside it is no grasp, a finger lands on its top). The
    narrowest of all when none has room; None for too few points."""
    if len(cloud) < FEWEST:
        return None
    angles = np.linspace(0.0, np.pi, DIRECTIONS, endpoint=False)
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    along = cloud[:, :2] @ directions.T  # (N, DIRECTIONS)
    low, high = np.quantile(along, [STRAY, 1.0 - STRAY], axis=0)
    candidates = [Across(directions[i], float(high[i] - low[i]), float((low[i] + high[i]) / 2))
                  for i in np.argsort(high - low)]  # fmt: skip
    above = np.zeros((0, 2)) if obstacles is None else obstacles[obstacles[:, 2] > height, :2]
    centre = cloud[:, :2].mean(axis=0)
    return next((c for c in candidates if c.width <= WIDEST and _room(c, centre, above)), candidates[0])


def _room(across: Across, centre: np.ndarray, above: np.ndarray) -> bool:
    """Whether neither open finger comes down on a point of ``above`` (N, 2), taking the target across ``across``."""
    middle = centred(np.append(centre, 0.0), across)[:2]
    for side in (1.0, -1.0):
        finger = middle + side * FINGER_REACH * across.direction
        if len(above) and float(np.min(np.linalg.norm(above - finger, axis=1))) < FINGER_ROOM:
            return False
    return True


def centred(point: np.ndarray, across: Across) -> np.ndarray:
    """``point`` (3,) moved along ``across.direction`` onto the middle of the target's extent there."""
    shift = across.middle - float(point[:2] @ across.direction)
    return point + np.append(across.direction * shift, 0.0)


def finger_turn(closing: np.ndarray, across: np.ndarray) -> float:
    """The turn (rad, about z, within a quarter turn either way) that brings the fingers' closing axis
    ``closing`` (its horizontal part) onto the direction ``across``: either way along it closes the same."""
    turn = float(np.arctan2(closing[0] * across[1] - closing[1] * across[0], closing[:2] @ across))
    return (turn + np.pi / 2) % np.pi - np.pi / 2
