"""Where one step of a plan takes its target in the scene the robot sees now: the object's poses along the way.

The plan's clouds and the observation's are both in a table frame (levelled, z = 0 on the
table), not in the same place on it. Registering the plan's target cloud at the step's first
keyframe against the observed target gives where it starts (``start``: plan coordinates to the
scene's); registering the reference's cloud at the next keyframe against the observed reference
gives where the goal is, the target ending relative to the reference as it did in the video
(its own motion between the keyframes, ``moved``, registered once on the plan's clouds). Without
a reference the target makes the video's displacement from where it is. The path between is the
video's: the target's keypoints' centre at every frame of the step (gaps where the tracker lost
them bridged straight), warped onto the new start and goal (``warp``), the rotation turning from
start to goal along it.

Registrations that fit equally well (a box, a basket or a plate turned half round fits as well)
are told apart by what the step must do: of the target's upright starts and the reference's
equal fits, the pair that turns the target least on the way (a box turned half round in the
hand wound the arm into itself). The video's own motion is the equal fit that turns it least;
where the video saw too little of the target to register it (a cube behind a basket's wall, 8
points), it is the displacement of its keypoints' centre along the step, unturned. A target
the video did not tip (moved upright, as everything a hand puts somewhere) turns only about the
vertical on the way: a box's start registered 20 degrees tipped otherwise tipped the hand by
as much, and its body struck the basket's rim.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay
from scipy.spatial.transform import Rotation, Slerp

from roboreel.schemas import codec
from roboreel.schemas.messages import ObjectGraph

from .registration import Registration, fits, register, tied, tilt, turn_from
from .steps import Step, cloud_of
from .warp import arc_fraction, warp

RIM = 0.02  # m: the least a carried target clears the reference's top by before it is over the reference
#: the share of the target's points its motion in the video must fit to be taken (as ``executor.FITNESS``)
SEEN = 0.3
UPRIGHT = np.radians(10.0)  # rad: starts tipped this much more than the most upright one are not upright
TIPPED = np.radians(15.0)  # rad: a target the video turns less than this off the vertical is carried upright
_AROUND = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])


@dataclass(frozen=True)
class StepMotion:
    poses: np.ndarray  # (T, 4, 4): the target's pose along the step, plan coordinates (first keyframe) to the scene's
    start: Registration  # the plan's target against the observed one
    reference: Registration | None  # the plan's reference (next keyframe) against the observed one


def step_path(graphs: list[ObjectGraph], step: Step) -> np.ndarray:
    """(T, 3): the target's keypoints' centre over the step's keyframes, each stretch going on from where the one
    before ended (the keypoints seen at each keyframe are other ones); a stretch in which the target was out of view
    is left out, bridged straight. Without any: from where it was to where it ended."""
    path = None
    for k in range(step.keyframe, step.last):
        stretch = centre_path(graphs[k], step.target)
        if stretch is None:
            continue
        path = stretch if path is None else np.concatenate([path, stretch[1:] + (path[-1] - stretch[0])])
    if path is None:
        return np.stack([cloud_of(graphs[k], step.target).mean(axis=0) for k in (step.keyframe, step.last)])
    return path


def centre_path(graph: ObjectGraph, target: str) -> np.ndarray | None:
    """(T, 3): the centre of the target's tracked keypoints at each frame to the next keyframe, NaN gaps bridged
    straight; None where none of its keypoints is seen at this keyframe."""
    tracked = [codec.array(p.trajectory) for p in graph.points if p.object == target]
    if not tracked:
        return None
    paths = np.stack(tracked).astype(np.float64)
    seen = np.isfinite(paths).all(axis=2)  # (keypoints, frames)
    centre = np.full((paths.shape[1], 3), np.nan)
    # the centre moves as the keypoints still seen at both frames move (their median step: a point whose depth jumped
    # does not throw it), so points lost midway do not drag it; where none is (the object moved too far for the
    # tracker, new points were sampled) it is the median of those seen
    centre[0] = np.median(paths[seen[:, 0], 0], axis=0) if seen[:, 0].any() else np.nan
    for t in range(1, paths.shape[1]):
        both = seen[:, t] & seen[:, t - 1]
        if both.any() and np.isfinite(centre[t - 1]).all():
            centre[t] = centre[t - 1] + np.median(paths[both, t] - paths[both, t - 1], axis=0)
        elif seen[:, t].any():
            centre[t] = np.median(paths[seen[:, t], t], axis=0)
    known = np.flatnonzero(np.isfinite(centre).all(axis=1))
    for d in range(3):
        centre[:, d] = np.interp(np.arange(len(centre)), known, centre[known, d])
    return centre


def step_motion(
    graphs: list[ObjectGraph],
    step: Step,
    observed: dict[str, np.ndarray],
    moved: np.ndarray | None = None,
    to_reference: bool = True,
) -> StepMotion:
    """The target's poses for ``step`` in the scene whose object clouds (its table frame) are ``observed``;
    ``moved`` is the target's motion between the step's keyframes in the plan (registered when not given). Without
    ``to_reference`` the target makes the video's motion from where it is, wherever the reference is now: what
    imitating the hand's motion does (the hand-motion baseline)."""
    before, after = graphs[step.keyframe], graphs[step.last]
    first, last = cloud_of(before, step.target), cloud_of(after, step.target)
    path = step_path(graphs, step)
    moved = _moved(first, last, path) if moved is None else moved
    starts = tied(fits(first, observed[step.target]))
    least = min(tilt(r.transform) for r in starts)
    starts = [r for r in starts if tilt(r.transform) <= least + UPRIGHT]
    start, reference = starts[0], None
    if step.reference is not None and to_reference:
        references = tied(fits(cloud_of(after, step.reference), observed[step.reference]))
        pairs = [(s, r) for s in starts for r in references]  # the one turning the target least, start to goal
        start, reference = min(pairs, key=lambda pair: turn_from(pair[0].transform[:3, :3])(pair[1].transform @ moved))
        goal = reference.transform @ moved
    else:  # the video's displacement, from where the target is now
        goal = np.eye(4)
        goal[:3, :3] = moved[:3, :3] @ start.transform[:3, :3]
        centre = first.mean(axis=0)
        goal[:3, 3] = start.transform[:3, :3] @ centre + start.transform[:3, 3] + (moved[:3, :3] @ centre
                      + moved[:3, 3] - centre) - goal[:3, :3] @ centre  # fmt: skip
    if tilt(moved) < TIPPED:
        goal = _about_vertical(goal, start.transform, first.mean(axis=0))
    poses = _poses(path, first.mean(axis=0), start.transform, goal)
    if reference is not None:
        poses = over_rim(poses, first, observed[step.reference])
    return StepMotion(poses, start, reference)


def _about_vertical(goal: np.ndarray, start: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """``goal`` with the turn from ``start`` left only about the vertical, ``centre``'s place (plan coordinates)
    unchanged."""
    turn = goal[:3, :3] @ start[:3, :3].T
    yaw = float(np.arctan2(turn[1, 0], turn[0, 0]))
    out = goal.copy()
    out[:3, :3] = Rotation.from_euler("z", yaw).as_matrix() @ start[:3, :3]
    out[:3, 3] = goal[:3, :3] @ centre + goal[:3, 3] - out[:3, :3] @ centre
    return out


def _moved(first: np.ndarray, last: np.ndarray, path: np.ndarray) -> np.ndarray:
    """The target's motion over the step in the video: its cloud at the first keyframe registered on its cloud at
    the last (the equal fit that turns it least), or, fitting fewer than ``SEEN`` of its points, the displacement of
    its keypoints' ``path``."""
    found = register(first, last, prefer=turn_from(np.eye(3)))
    if found.fitness >= SEEN:
        return found.transform
    out = np.eye(4)
    out[:3, 3] = path[-1] - path[0]
    return out


def over_rim(poses: np.ndarray, target: np.ndarray, reference: np.ndarray, margin: float = RIM) -> np.ndarray:
    """``poses`` raised where the target (its cloud ``target`` in plan coordinates) would pass lower than
    ``margin`` over the reference's top in transit: no longer over where it started, not yet over the reference
    (the observed cloud ``reference``'s footprint). The video's carry cleared the rim by its own margin, which a
    registration a centimetre off eats up; the lift from the start and the descent over the reference stay the
    video's."""
    if len(reference) < 3 or not len(target):
        return poses
    footprint = Delaunay(reference[:, :2])
    top = float(reference[:, 2].max())
    start = target @ poses[0, :3, :3].T + poses[0, :3, 3]
    home, radius = start[:, :2].mean(axis=0), float(np.ptp(start[:, :2], axis=0).max()) / 2
    out = poses.copy()
    for pose in out:
        placed = target @ pose[:3, :3].T + pose[:3, 3]
        centre = placed[:, :2].mean(axis=0)
        # all of it and a margin round it: the footprint's edge is the rim's outer face
        around = (placed[:, None, :2] + margin * _AROUND[None]).reshape(-1, 2)
        over = bool((footprint.find_simplex(around) >= 0).all())
        transit = np.linalg.norm(centre - home) > radius and not over
        lowest = float(placed[:, 2].min())
        if transit and lowest < top + margin:
            pose[2, 3] += top + margin - lowest
    return out


def _poses(path: np.ndarray, centre: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Poses whose image of ``centre`` follows ``path`` warped from ``start``'s image of it to ``goal``'s, the
    rotation slerped from ``start``'s to ``goal``'s by the path's arc length."""
    ends = [pose[:3, :3] @ centre + pose[:3, 3] for pose in (start, goal)]
    positions = warp(path, *ends)
    turn = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([start[:3, :3], goal[:3, :3]])))
    rotations = turn(arc_fraction(path)).as_matrix()
    poses = np.repeat(np.eye(4)[None], len(path), axis=0)
    poses[:, :3, :3] = rotations
    poses[:, :3, 3] = positions - np.einsum("tij,j->ti", rotations, centre)
    return poses
