"""An object's rigid motion between two point clouds: FPFH features matched by RANSAC, then refined by ICP.

ORION registers the demonstration's object clouds against the new observation to know where each
object is now. Global registration needs no initial guess (the object may be anywhere on the
table): both clouds are downsampled to ``voxel`` metres, normals and FPFH features computed at
radii of a few voxels, and correspondences chosen by RANSAC with edge-length and distance
checks. ICP (point to plane) then refines the transform on the full clouds. ``fitness`` (the
share of source points with a partner within the final distance) and ``rmse`` say how well it
went; an execution that finds a poor fit says so rather than act on it.

A box, a basket or a plate fits its own cloud turned half a turn (or tipped on a side) as well
as unturned: which of the equal fits is meant is not in the points. ``prefer`` ranks the
candidates that fit within ``TIE`` of the best (``tied``), and an execution tells them apart by
what its step must do (``step_motion``: a basket taken half a turn round made its box turn 180
degrees in the hand on the way, which wound the arm into itself).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .pointclouds import cloud, open3d

#: points a cloud needs to be registered at all (FPFH needs normals, normals need neighbours)
FEWEST = 10
#: fitness: candidates this near the best fit equally well (a symmetric object's turns), and ``prefer`` picks
TIE = 0.02


@dataclass(frozen=True)
class Registration:
    transform: np.ndarray  # (4, 4): source points to where they are in the target
    fitness: float  # the share of source points with a target point within the ICP distance
    rmse: float  # m, over those


def _features(points, voxel: float):
    o3d = open3d()
    down = points.voxel_down_sample(voxel)
    down.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * voxel, max_nn=30))
    fpfh = o3d.pipelines.registration.compute_fpfh_feature(
        down, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * voxel, max_nn=100)
    )
    return down, fpfh


#: Turns about the vertical tried from the clouds' centres: both clouds are in a table frame (z up), so what is
#: unknown is mostly where the object stands and how it is turned.
YAWS = 12


def _upright_starts(source: np.ndarray, target: np.ndarray) -> list[np.ndarray]:
    """Transforms that put the source's centre on the target's, turned by each of ``YAWS`` angles about z."""
    starts = []
    for k in range(YAWS):
        angle = 2 * np.pi * k / YAWS
        c, s = np.cos(angle), np.sin(angle)
        pose = np.eye(4)
        pose[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
        pose[:3, 3] = target.mean(axis=0) - pose[:3, :3] @ source.mean(axis=0)
        starts.append(pose)
    return starts


def spacing(points: np.ndarray) -> float:
    """The median distance from a point to its nearest neighbour (m): how densely a camera saw the object."""
    if len(points) < 2:
        return 0.0
    gaps, _ = cKDTree(points).query(points, k=2)
    return float(np.median(gaps[:, 1]))


def fits(
    source: np.ndarray,
    target: np.ndarray,
    voxel: float = 0.003,
    hypotheses: int = 3,
    iterations: int = 300_000,
    seed: int = 0,
) -> list[Registration]:
    """Every candidate transform taking the ``source`` cloud (N, 3) onto the ``target`` cloud (M, 3), both metres,
    refined and scored, the best fit first (``register`` picks one).

    Objects are nearly symmetric (a mug but for its handle): a RANSAC draw may settle on a turn
    about the axis that fits almost as well, so ``hypotheses`` draws (seeded) are each refined by ICP
    beside ICP from ``YAWS`` upright starts; the handle is what tells them apart, hence voxels of
    a few millimetres; coarser where a camera saw the object sparsely (1.5 times its points' spacing)."""
    if min(len(source), len(target)) < FEWEST:  # an object the camera hardly sees: nothing to fit, a failed fit
        return [Registration(np.eye(4), 0.0, float("inf"))]
    o3d = open3d()
    reg = o3d.pipelines.registration
    voxel = max(voxel, 1.5 * max(spacing(source), spacing(target)))  # a sparse cloud's normals need neighbours
    src, tgt = cloud(source), cloud(target)
    src_down, src_fpfh = _features(src, voxel)
    tgt_down, tgt_fpfh = _features(tgt, voxel)
    for points in (src, tgt):
        points.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * voxel, max_nn=30))
    distance = 1.5 * voxel
    checks = [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(distance)]
    candidates = []
    for start in _upright_starts(source, target):  # a small object's few points give FPFH little to match
        near = reg.registration_icp(src, tgt, 4 * voxel, start, reg.TransformationEstimationPointToPoint())
        fine = reg.registration_icp(src, tgt, voxel, near.transformation, reg.TransformationEstimationPointToPlane())
        candidates += [near.transformation, fine.transformation]  # point to plane needs normals a few points lack
    for draw in range(hypotheses):
        o3d.utility.random.seed(seed + draw)  # RANSAC's draws: the same clouds give the same answer
        coarse = reg.registration_ransac_based_on_feature_matching(
            src_down, tgt_down, src_fpfh, tgt_fpfh, True, distance, reg.TransformationEstimationPointToPoint(False),
            3, checks, reg.RANSACConvergenceCriteria(iterations, 0.9999),
        )  # fmt: skip
        fine = reg.registration_icp(src, tgt, voxel, coarse.transformation, reg.TransformationEstimationPointToPlane())
        candidates.append(fine.transformation)
    scored = []
    for transform in candidates:
        fit = reg.evaluate_registration(src, tgt, voxel, transform)
        scored.append(Registration(np.asarray(transform).copy(), float(fit.fitness), float(fit.inlier_rmse)))
    return sorted(scored, key=lambda r: (-r.fitness, r.rmse))


def tied(found: list[Registration]) -> list[Registration]:
    """Those of ``found`` (best first) that fit within ``TIE`` of the best: equal fits of a symmetric object."""
    return [r for r in found if r.fitness >= found[0].fitness - TIE]


def register(
    source: np.ndarray, target: np.ndarray, prefer: Callable[[np.ndarray], float] | None = None
) -> Registration:
    """The rigid transform taking the ``source`` cloud onto the ``target`` cloud (``fits``, its settings): the best
    fit, or with ``prefer``, of the candidates within ``TIE`` of it, the one with the least cost (a (4, 4)
    transform's)."""
    found = fits(source, target)
    return found[0] if prefer is None else min(tied(found), key=lambda r: prefer(r.transform))


def tilt(transform: np.ndarray) -> float:
    """Radians the transform tips the vertical: an object standing on the table stands on it after."""
    return float(np.arccos(np.clip(transform[2, 2], -1.0, 1.0)))


def turn_from(rotation: np.ndarray) -> Callable[[np.ndarray], float]:
    """The cost of a transform: radians its rotation is from ``rotation`` (3, 3)."""

    def cost(transform: np.ndarray) -> float:
        relative = transform[:3, :3] @ rotation.T
        return float(np.arccos(np.clip((np.trace(relative) - 1.0) / 2.0, -1.0, 1.0)))

    return cost
