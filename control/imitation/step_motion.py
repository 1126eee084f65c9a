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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from roboreel.schemas import codec
from roboreel.schemas.messages import ObjectGraph

from .registration import Registration, register
from .steps import Step
from .warp import arc_fraction, warp


@dataclass(frozen=True)
class StepMotion:
    poses: np.ndarray  # (T, 4, 4): the target's pose along the step, plan coordinates (first keyframe) to the scene's
    start: Registration  # the plan's target against the observed one
    reference: Registration | None  # the plan's reference (next keyframe) against the observed one


def cloud_of(graph: ObjectGraph, name: str) -> np.ndarray:
    node = next((o for o in graph.objects if o.name == name), None)
    return np.zeros((0, 3)) if node is None else codec.array(node.points).astype(np.float64)


def centre_path(graph: ObjectGraph, target: str) -> np.ndarray:
    """(T, 3): the centre of the target's tracked keypoints at each frame of the step, NaN gaps bridged straight."""
    paths = np.stack([codec.array(p.trajectory) for p in graph.points if p.object == target]).astype(np.float64)
    seen = np.isfinite(paths).all(axis=2)  # (keypoints, frames)
    centre = np.full((paths.shape[1], 3), np.nan)
    # the centre moves as the keypoints still seen at both frames move, so points lost midway do not drag it
    centre[0] = np.nanmean(paths[:, 0], axis=0)
    for t in range(1, paths.shape[1]):
        both = seen[:, t] & seen[:, t - 1]
        step = (paths[both, t] - paths[both, t - 1]).mean(axis=0) if both.any() else np.full(3, np.nan)
        centre[t] = centre[t - 1] + step if np.isfinite(step).all() else np.nan
    known = np.flatnonzero(np.isfinite(centre).all(axis=1))
    for d in range(3):
        centre[:, d] = np.interp(np.arange(len(centre)), known, centre[known, d])
    return centre


def step_motion(
    graphs: list[ObjectGraph], step: Step, observed: dict[str, np.ndarray], moved: np.ndarray | None = None
) -> StepMotion:
    """The target's poses for ``step`` in the scene whose object clouds (its table frame) are ``observed``;
    ``moved`` is the target's motion between the step's keyframes in the plan (registered when not given)."""
    before, after = graphs[step.keyframe], graphs[step.keyframe + 1]
    first, last = cloud_of(before, step.target), cloud_of(after, step.target)
    moved = register(first, last).transform if moved is None else moved
    start = register(first, observed[step.target])
    reference = None
    if step.reference is not None:
        reference = register(cloud_of(after, step.reference), observed[step.reference])
        goal = reference.transform @ moved
    else:  # the video's displacement, from where the target is now
        goal = np.eye(4)
        goal[:3, :3] = moved[:3, :3] @ start.transform[:3, :3]
        centre = first.mean(axis=0)
        goal[:3, 3] = start.transform[:3, :3] @ centre + start.transform[:3, 3] + (moved[:3, :3] @ centre
                      + moved[:3, 3] - centre) - goal[:3, :3] @ centre  # fmt: skip
    return StepMotion(_poses(centre_path(before, step.target), first.mean(axis=0), start.transform, goal), start,
                      reference)  # fmt: skip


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
