"""Video-imitation benchmark: building ORION's plan from a video, stage by stage, and registration against open3d bare.

Run ``python benchmarks/imitate.py`` (about a minute) or ``python benchmarks/imitate.py --quick``
(a 30-frame video, one registration each, used by a smoke test).

What is measured, and why
-------------------------
- **Plan building** (``learn.orion.plan.build_plan``) on a 60-frame 128 x 128 ``sim:pick_place_cube``
  video recorded by ``reel record-video`` into the scratch folder: reading the episode, localizing
  the objects, tracking their keypoints, lifting them into the table's frame (the plane fit
  included), cutting keyframes and building the object graphs, each stage timed on its own (best
  of ``repeats``). There is no baseline to divide by (no other tool builds this plan); the split
  says where the time goes.
- **Registration** (``control.imitation.registration.register``): a mug's cloud (4,000 points,
  resampled and moved by a known rigid motion) against open3d's own pipeline called bare on the
  same clouds with the same settings (voxel downsampling, normals and FPFH features, the same
  seeded RANSAC hypotheses, point-to-plane ICP on each, the best kept), the two alternating, best
  of ``repeats``. Ours also starts ICP from the clouds' centres at twelve turns about the table's
  normal (what finds a small object's pose where FPFH has too few points to match), which the
  ratio includes. Target: ours / open3d <= 1.2 (what our wrapping and those starts cost).

The exit code is 0 whatever the results (this is a report) unless registration lands more than
5 mm or 2 degrees from the known motion.
"""

from __future__ import annotations

import functools
import os
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from report import pass_mark, run_in_scratch, scratch_parser, version
from rich.console import Console
from scipy.spatial.transform import Rotation

from roboreel.cli.main import main as reel
from roboreel.control.imitation.pointclouds import cloud, open3d
from roboreel.control.imitation.registration import register
from roboreel.learn.orion import plan
from roboreel.learn.orion.keyframes import keyframes
from roboreel.learn.orion.video import read_video
from roboreel.replay.index import episodes_in

TARGET = 1.2
VOXEL, HYPOTHESES, ITERATIONS = 0.003, 3, 300_000  # registration.fits's defaults, given to both


@dataclass(frozen=True)
class Sizes:
    frames: int
    repeats: int


FULL = Sizes(frames=60, repeats=3)
QUICK = Sizes(frames=30, repeats=1)


def plan_stages(video_path: Path, repeats: int) -> dict[str, float]:
    """Best-of-``repeats`` seconds of each stage of building the plan."""
    settings = plan.PlanSettings()
    best: dict[str, float] = {}

    def timed(name: str, fn, *args):
        start = time.perf_counter()
        out = fn(*args)
        best[name] = min(best.get(name, float("inf")), time.perf_counter() - start)
        return out

    for _ in range(repeats):
        video = timed("read the video", read_video, video_path)
        objects = plan.task_objects(video)
        masks = timed("localize (segmentation)", plan.localize, video, objects)
        tracked = timed("track keypoints (Lucas-Kanade)", plan.track_keypoints, video, masks, settings)
        level = timed("the table plane (RANSAC)", plan.levelling, video, objects)
        points = timed("lift into 3-D", plan.lift, video, tracked, level)
        frames = timed("keyframes (change points)", keyframes, points.tracks, points.visible, settings.penalty)
        timed("object graphs", plan.graphs, video, objects, level, frames, points, settings)
    return best


def mug(seed: int) -> np.ndarray:
    cup = trimesh.creation.annulus(r_min=0.035, r_max=0.04, height=0.09)
    handle = trimesh.creation.box(extents=[0.03, 0.012, 0.05])
    handle.apply_translation([0.052, 0, 0.005])
    points, _ = trimesh.sample.sample_surface(trimesh.util.concatenate([cup, handle]), 4000, seed=seed)
    return np.asarray(points)


def bare(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """open3d's pipeline as its tutorial calls it, with registration.fits's settings: the baseline."""
    o3d = open3d()
    reg, search = o3d.pipelines.registration, o3d.geometry.KDTreeSearchParamHybrid
    src, tgt = cloud(source), cloud(target)
    downs = [p.voxel_down_sample(VOXEL) for p in (src, tgt)]
    for p in (*downs, src, tgt):
        p.estimate_normals(search(radius=2 * VOXEL, max_nn=30))
    features = [reg.compute_fpfh_feature(d, search(radius=5 * VOXEL, max_nn=100)) for d in downs]
    distance = 1.5 * VOXEL
    checks = [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(distance)]
    best = None
    for draw in range(HYPOTHESES):
        o3d.utility.random.seed(draw)
        coarse = reg.registration_ransac_based_on_feature_matching(
            *downs, *features, True, distance, reg.TransformationEstimationPointToPoint(False), 3, checks,
            reg.RANSACConvergenceCriteria(ITERATIONS, 0.9999),
        )  # fmt: skip
        fine = reg.registration_icp(src, tgt, VOXEL, coarse.transformation, reg.TransformationEstimationPointToPlane())
        if best is None or (fine.fitness, -fine.inlier_rmse) > (best.fitness, -best.inlier_rmse):
            best = fine
    return np.asarray(best.transformation)


def run(sizes: Sizes, directory: Path, console: Console) -> None:
    console.print(
        f"python {platform.python_version()}, open3d {version('open3d-cpu')}, opencv "
        f"{version('opencv-python-headless')}, ruptures {version('ruptures')}, {os.cpu_count()} CPUs, load "
        f"{os.getloadavg()[0]:.1f}",
        highlight=False,
    )
    videos = directory / "video"
    argv = ["record-video", "--source", "sim:pick_place_cube", "--out", str(videos), "--frames", str(sizes.frames)]
    if reel(argv) != 0:
        raise SystemExit("error: recording the benchmark's video failed")
    stages = plan_stages(episodes_in(videos)[0], sizes.repeats)
    console.print(f"\n[bold]Building the plan[/bold] of a {sizes.frames}-frame 128 x 128 video (best of "
                  f"{sizes.repeats})")  # fmt: skip
    for name, seconds in stages.items():
        console.print(f"  {name:<34} {seconds * 1000:8.1f} ms", highlight=False)
    console.print(f"  {'in all':<34} {sum(stages.values()) * 1000:8.1f} ms", highlight=False)

    rotation = Rotation.from_euler("zyx", [70, 10, -5], degrees=True)
    translation = np.array([0.12, -0.05, 0.02])
    rng = np.random.default_rng(0)
    source, target = mug(1), rotation.apply(mug(2)) + translation + rng.normal(0, 0.0005, (4000, 3))
    best = {"ours": float("inf"), "open3d": float("inf")}
    found = {}
    for rep in range(sizes.repeats):
        for who in ("ours", "open3d") if rep % 2 == 0 else ("open3d", "ours"):
            start = time.perf_counter()
            found[who] = register(source, target).transform if who == "ours" else bare(source, target)
            best[who] = min(best[who], time.perf_counter() - start)
    angle = np.degrees((Rotation.from_matrix(found["ours"][:3, :3]) * rotation.inv()).magnitude())
    offset = np.linalg.norm(found["ours"][:3, 3] - translation)
    ratio = best["ours"] / best["open3d"]
    console.print(f"\n[bold]Registration[/bold] of a mug (4,000 points, {HYPOTHESES} hypotheses): ours "
                  f"{best['ours']:.2f} s, open3d bare {best['open3d']:.2f} s; ours off by {angle:.2f} deg, "
                  f"{offset * 1000:.1f} mm", highlight=False)  # fmt: skip
    console.print("\n[bold]Targets[/bold]")
    console.print(f"registration ours/open3d {ratio:.2f} <= {TARGET:g}: {pass_mark(ratio <= TARGET)}", highlight=False)
    close = angle <= 2.0 and offset <= 0.005
    console.print(f"registration within 5 mm / 2 deg: {pass_mark(close)}", highlight=False)
    if not close:
        raise SystemExit("error: registration missed the known motion")


def main(argv: list[str] | None = None) -> int:
    parser = scratch_parser(__doc__, "a 30-frame video, one run each")
    args = parser.parse_args(argv)
    sizes = QUICK if args.quick else FULL
    return run_in_scratch(functools.partial(run, sizes), "roboreel-imitate-", args.dir, args.keep)


if __name__ == "__main__":
    sys.exit(main())
