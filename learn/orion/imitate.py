"""``reel imitate``: a video's plan built (or read back from its sidecar) and executed by the robot in new layouts.

Each layout is a reset of the task with a seed the video did not use, the robot's cameras
publishing their segmentation (``RobotSetup.segmentation``), the plan's policy
(``control.imitation.executor.PlanPolicy``) commanding it through the robot loop, and every
execution recorded as an episode under ``OUT/<task>/``. A failed layout says why: the policy's own
reason (no keyframe matched, a registration that fit too little) or the rollout's (out of steps
with the goal's predicates it left unmet).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from roboreel.control.imitation.executor import PlanPolicy
from roboreel.control.rollouts import RobotSetup, Rollouts
from roboreel.control.world.cameras import CAMERA_NAMES
from roboreel.learn.errors import ConfigError
from roboreel.schemas import plan as plans

from .colour_masks import colour_masks, sim_colours
from .plan import PlanSettings, build_plan, task_objects
from .video import VideoError, read_video

#: The robot cameras the plan is executed with, their clouds fused: agentview sees the whole table from the front,
#: but an object behind another only in a few pixels (the mug behind the cabinet: 1-23 of them); the side camera and
#: the hand's, from above, see it whole.
CAMERAS = ("agentview", "side", "eye_in_hand")
#: Control steps an execution is given for each step of its plan: a pick and place takes 350-650 of them.
STEP_BUDGET = 600


@dataclass(frozen=True)
class Layout:
    seed: int
    success: bool
    steps: int
    reason: str  # why it failed ("" when it succeeded)
    episode: Path


@dataclass(frozen=True)
class Imitation:
    video: Path
    plan: Path
    task: str
    layouts: tuple[Layout, ...]
    method: str = "orion"

    @property
    def success_rate(self) -> float:
        return sum(layout.success for layout in self.layouts) / len(self.layouts) if self.layouts else 0.0

    def to_dict(self) -> dict:
        return {"video": str(self.video), "plan": str(self.plan), "task": self.task, "method": self.method,
                "success_rate": self.success_rate,
                "layouts": [{"seed": la.seed, "success": la.success, "steps": la.steps, "reason": la.reason,
                             "episode": str(la.episode)} for la in self.layouts]}  # fmt: skip


#: ``reel imitate --method``: ORION, and the seed's two baselines on the same video and layouts
METHODS = {
    "orion": ("lk", True),  # keypoints tracked by Lucas-Kanade; the target carried to where its reference says
    "hand": ("lk", False),  # the same plan; each step the video's motion from where the target is (the hand's)
    "flow": ("flow", True),  # ORION with the keypoints carried by dense optical flow (Farnebäck) instead
}


def plan_of(video: Path, tracker: str = "lk", colours: dict | None = None) -> tuple[Path, list]:
    """The video's plan (its keypoints followed by ``tracker``; with ``colours``, its objects localized by them, the
    OpenCV backend, instead of by the video's segmentation): its sidecar's when there is one, else built now and
    written there."""
    variant = "-".join(v for v in ("colour" if colours is not None else "", "" if tracker == "lk" else tracker) if v)
    path = plans.plan_path(video, variant or "lk")
    if path.exists():
        return path, plans.read_plan(path)
    seen = read_video(video)
    graphs = build_plan(colour_masks(seen, colours) if colours is not None else seen, PlanSettings(tracker=tracker))
    return plans.write_plan(path, graphs), graphs


def layout_seeds(first: int, count: int, used: int) -> list[int]:
    """``count`` seeds from ``first`` on, the video's own (``used``) left out."""
    seeds, seed = [], first
    while len(seeds) < count:
        if seed != used:
            seeds.append(seed)
        seed += 1
    return seeds


def imitate(
    video: Path,
    task: str,
    layouts: int,
    seed: int,
    out: Path,
    max_steps: int | None = None,
    progress: Callable[[Layout], None] = lambda layout: None,
    method: str = "orion",
    colours: dict | None = None,
    cameras: tuple[str, ...] = CAMERAS,
) -> Imitation:
    """``colours`` (object name -> RGB; {} for a ``sim:`` video's own objects' colours): localize the objects by
    colour (the OpenCV backend) rather than by the video's segmentation. ``cameras``: the robot's cameras whose
    clouds are fused to see the objects. ``max_steps``: control steps before an execution fails (None:
    ``STEP_BUDGET`` for each step of the plan)."""
    if method not in METHODS:
        raise VideoError(f"unknown imitation method {method!r}; known: {', '.join(METHODS)}")
    tracker, to_reference = METHODS[method]
    unknown = sorted(set(cameras) - set(CAMERA_NAMES))
    if unknown or not cameras:
        what = f"camera {unknown[0]!r}: the robot has no such camera" if unknown else "no camera given"
        raise ConfigError(f"{what}; the robot's cameras are {', '.join(CAMERA_NAMES)} (--camera NAME)")
    if colours is not None and not colours:
        colours = sim_colours(task, task_objects(read_video(video)))
    path, graphs = plan_of(video, tracker, colours)
    used = read_video(video).seed
    policy = PlanPolicy(graphs, {}, cameras, to_reference=to_reference)
    budget = max_steps or STEP_BUDGET * max(1, len(policy.plan_steps))
    done = []
    with Rollouts(RobotSetup(task, cameras, segmentation=True), policy, name=f"imitate {video.name}") as rollouts:
        policy.ids = dict(rollouts.robot_info["segmentation_ids"])
        for layout_seed in layout_seeds(seed, layouts, used):
            rollout = rollouts.run(out / task.replace("/", "__"), layout_seed, max_steps=budget)
            reason = "" if rollout.success else (policy.failure or rollout.reason)
            done.append(Layout(layout_seed, rollout.success, rollout.steps, reason, rollout.path))
            progress(done[-1])
    return Imitation(video, path, task, tuple(done), method)
