"""An object's rigid motion between two point clouds: FPFH features matched by RANSAC, then refined by ICP.

ORION registers the demonstration's object clouds against the new observation to know where each
object is now. Global registration needs no initial guess (the object may be anywhere on the
table): both clouds are downsampled to ``voxel`` metres, normals and FPFH features computed at
radii of a few voxels, and correspondences chosen by RANSAC with edge-length and distance
checks. ICP (point to plane) then refines the transform on the full clouds. ``fitness`` (the
share of source points with a partner within the final distance) and ``rmse`` say how well it
went; an execution that finds a poor fit says so rather than act on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .pointclouds import cloud, open3d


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


def register(
    source: np.ndarray,
    target: np.ndarray,
    voxel: float = 0.003,
    hypotheses: int = 3,
    iterations: int = 300_000,
    seed: int = 0,
) -> Registration:
    """The rigid transform taking the ``source`` cloud (N, 3) onto the ``target`` cloud (M, 3), both metres.

    Objects are nearly symmetric (a mug but for its handle): a RANSAC draw may settle on a turn
    about the axis that fits almost as well, so ``hypotheses`` draws (seeded) are each refined by ICP
    and the one that fits the most points wins; the handle is what tells them apart, hence voxels of
    a few millimetres."""
    o3d = open3d()
    reg = o3d.pipelines.registration
    src, tgt = cloud(source), cloud(target)
    src_down, src_fpfh = _features(src, voxel)
    tgt_down, tgt_fpfh = _features(tgt, voxel)
    for points in (src, tgt):
        points.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * voxel, max_nn=30))
    distance = 1.5 * voxel
    checks = [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(distance)]
    best = None
    for draw in range(hypotheses):
        o3d.utility.random.seed(seed + draw)  # RANSAC's draws: the same clouds give the same answer
        coarse = reg.registration_ransac_based_on_feature_matching(
            src_down, tgt_down, src_fpfh, tgt_fpfh, True, distance, reg.TransformationEstimationPointToPoint(False),
            3, checks, reg.RANSACConvergenceCriteria(iterations, 0.9999),
        )  # fmt: skip
        fine = reg.registration_icp(src, tgt, voxel, coarse.transformation, reg.TransformationEstimationPointToPlane())
        if best is None or (fine.fitness, -fine.inlier_rmse) > (best.fitness, -best.inlier_rmse):
            best = fine
    return Registration(np.asarray(best.transformation).copy(), float(best.fitness), float(best.inlier_rmse))
