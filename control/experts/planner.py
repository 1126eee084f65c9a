"""A scripted expert for any task: the goal predicates, in order, each done by one skill.

``On``/``In`` become pick-and-place (into a drawer: opened first if it is not), ``Open``/``Close``
a drawer pull or push or a door swung round its hinge, ``TurnOn``/``TurnOff`` a push of the knob's
lever, ``Up`` a pick and hold. A predicate already true is skipped. Tasks whose goal is a final
state reached through a sequence (``kitchen``) carry an explicit plan.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from ...schemas.command import Command
from ..env import PandaEnv
from ..tasks.predicates import PredicateEvaluator, drawer_of, resolve_articulation, resolve_place
from ..tasks.spec import Predicate, TaskSpec
from ..world.parts import Articulation, Part
from . import doors, drawers, knobs, room
from .context import SkillContext, SkillFailed
from .motion import MotionStyle, Mover
from .pick_place import PickPlace

SETTLE_STEPS = 10
PLACING = ("On", "In")
STEPS_PER_SKILL = 500  # a safety net: every move has its own budget from its length


def plan_for(task: TaskSpec) -> tuple[Predicate, ...]:
    """What the expert does, one skill per predicate: the task's plan, or else its goal in order, except that what
    goes in a drawer goes in before the drawer is closed (LIBERO-10's "put the bowl in the bottom drawer and close
    it" lists the Close first), and what something is stacked on is moved first (LIBERO-90's "stack the left bowl on
    the right bowl and place them in the tray": a bowl with another nested in it has no rim left to take)."""
    if task.plan:
        return task.plan
    goal = list(task.goal)
    for closing in (p for p in task.goal if p.name == "Close"):
        filling = [p for p in goal if p.name == "In" and p.args[1] == closing.args[0]]
        goal = [p for p in goal if p not in filling]
        at = goal.index(closing)
        goal[at:at] = filling
    for stacking in (p for p in task.goal if p.name in PLACING):
        moving = [p for p in goal if p.name in PLACING and p.args[0] == stacking.args[1]]
        goal = [p for p in goal if p not in moving]
        at = goal.index(stacking)
        goal[at:at] = moving
    return tuple(goal)


class ScriptedExpert:
    def __init__(self, env: PandaEnv, rng: np.random.Generator) -> None:
        self.env = env
        self.rng = rng
        env.controller.kinematics.set_joints(env.observe()["joint_pos"])
        down = env.tcp_pose()[:3, :3]
        self.mover = Mover(env, MotionStyle.sample(rng), down)
        self.ctx = SkillContext(env, self.mover, rng)
        self.pick_place = PickPlace(self.ctx)
        self.skills = 0  # skills begun: the plan's, and those the plan's need first (opening a drawer)
        #: the step of the plan being done now: its index and its predicate (what a demonstration's phases are)
        self.skill: tuple[int, str] | None = None
        self.plan = plan_for(env.task)
        args = [arg for predicate in self.plan for arg in predicate.args]
        #: the parts the plan is about (as themselves or by their regions): never set aside to make room
        self.named = {name for name in env.scene.parts if any(a == name or a.startswith(f"{name}_") for a in args)}

    def budget(self) -> int:
        """Steps the expert may take so far: ``STEPS_PER_SKILL`` per skill begun, and at least per step of the plan
        (a safety net; every move has its own budget from its length)."""
        return STEPS_PER_SKILL * max(self.skills, len(self.plan))

    def commands(self) -> Iterator[Command]:
        env = self.env
        plan = self.plan
        for i, predicate in enumerate(plan):
            check = PredicateEvaluator(env.model, env.task, env.scene.parts, (predicate,))
            check.remember_start(env.data)
            if predicate.name != "Up" and all(check.values(env.data)):
                continue
            # A drawer that something is put in later is pulled out all the way.
            wide = any(later.name == "In" and later.args[1] == predicate.args[0] for later in plan[i + 1 :])
            # Something put where something else goes later leaves it room.
            shared = predicate.name in PLACING and any(
                later.name in PLACING and later.args[1] == predicate.args[1] for later in plan[i + 1 :]
            )
            self.skills += 1
            self.skill = (i, str(predicate))
            yield from self._skill(predicate, wide, shared)
        yield from self.mover.hold(SETTLE_STEPS)

    def _skill(self, p: Predicate, wide: bool, shared: bool = False) -> Iterator[Command]:
        env, parts = self.env, self.env.scene.parts
        if p.name in PLACING:
            obj = parts[p.args[0]]
            place = resolve_place(env.model, env.task, parts, p.args[1], contain=p.name == "In")
            drawer = drawer_of(env.model, parts, place)
            if drawer and not self._open_wide(drawer[1]):  # a goal may only say what ends in the drawer
                if room.covered_when_open(self.ctx, obj, drawer[1]):  # moved aside first, or the drawer covers it
                    spot = room.spot_clear_of(self.ctx, obj, drawer[1])
                    if spot is None:
                        raise SkillFailed(f"no room to move {obj.name} from under {drawer[1].joint}")
                    self.skills += 1
                    yield from self.pick_place.pick(obj)
                    yield from self.pick_place.place(obj, spot)
                self.skills += 1
                yield from drawers.pull_open(self.ctx, drawer[1], True, wide=True)
            # Into a drawer, a bowl is best held by its outer side: the hand then stays clear of the cabinet.
            toward = self.ctx.drawer_out(drawer[1]) if drawer else None
            yield from self._clear_way(obj, toward)
            yield from self.pick_place.pick(obj, toward=toward)
            yield from self.pick_place.place(obj, place, shared=shared)
        elif p.name == "Up":
            yield from self._clear_way(parts[p.args[0]], None)
            yield from self.pick_place.pick(parts[p.args[0]])
        else:
            art = resolve_articulation(env.model, env.task, parts, p.args[0]).articulation
            opening = p.name in ("Open", "TurnOn")
            if art.kind == "drawer":
                yield from drawers.pull_open(self.ctx, art, opening, wide=wide)
            elif art.kind in ("knob", "button"):
                yield from knobs.turn(self.ctx, art, opening)
            elif art.kind == "door":
                yield from doors.swing(self.ctx, art, opening)
            else:
                raise SkillFailed(f"no scripted skill operates a {art.kind} yet ({p})")

    def _clear_way(self, obj: Part, toward: np.ndarray | None) -> Iterator[Command]:
        """Set aside what stands where the hand must come down for ``obj`` (``PickPlace.blocker``), if anything."""
        blocker = self.pick_place.blocker(obj, toward, keep=self.named)
        spot = room.spot_clear_of(self.ctx, blocker, avoid=obj) if blocker is not None else None
        if blocker is not None and spot is not None:
            self.skills += 1
            yield from self.pick_place.pick(blocker)
            yield from self.pick_place.place(blocker, spot)

    def _open_wide(self, drawer: Articulation) -> bool:
        """Whether ``drawer`` is out far enough for something to go in it from above (``drawers.pull_open``'s wide)."""
        joint = self.env.model.joint(drawer.joint)
        end = float(self.env.model.jnt_range[joint.id][1])
        return float(self.env.data.qpos[joint.qposadr[0]]) >= end - drawers.WIDE_ENOUGH


@dataclass(frozen=True)
class ExpertResult:
    seed: int
    success: bool
    steps: int
    failure: str = ""


def run_expert(
    env: PandaEnv,
    seed: int,
    *,
    max_steps: int | None = None,
    on_step: Callable[[Command, dict, dict], None] | None = None,
) -> ExpertResult:
    """Reset with ``seed`` and let the expert act until its plan ends (or ``max_steps``, by default
    the expert's ``budget``)."""
    env.reset(seed)
    expert = ScriptedExpert(env, np.random.default_rng(seed + 10_000))
    steps, failure = 0, ""
    try:
        for command in expert.commands():
            obs, info = env.step(command)
            steps += 1
            if on_step is not None:
                on_step(command, obs, info)
            budget = max_steps or expert.budget()
            if steps >= budget:
                failure = f"ran out of steps ({budget})"
                break
    except SkillFailed as exc:
        failure = str(exc)
    goal = env.goal_values()
    success = all(goal.values())
    missed = ", ".join(name for name, value in goal.items() if not value)
    return ExpertResult(seed, success, steps, "" if success else failure or f"goal not reached: {missed} false")
