"""What a simulated episode recorded about its run, ready to be re-simulated.

A roboreel episode of a simulated robot carries its task (``task.yaml``), the full simulator
state after every control step (``<robot>/sim_state``, with the servo targets) and every
action the robot applied (``<robot>/action``, stamped with the simulated time it was
applied at). Restoring a state and applying the actions stamped at it through the same
controller must land on the next recorded state (ARCHITECTURE.md section 4).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...replay.episode_reader import EpisodeReader
from ...schemas.codec import to_ns
from ...schemas.command import Command
from ...schemas.episode_meta import EpisodeMetadata
from ...schemas.errors import RoboreelError
from ..env import EnvState, PandaEnv
from ..state_messages import env_state_from
from ..tasks.loader import load_task_file
from ..tasks.spec import TaskSpec

TASK_ATTACHMENT = "task.yaml"


class NotResimulable(RoboreelError, ValueError):
    """The episode lacks what re-simulation needs; the message names the file and what is missing."""


@dataclass
class RecordedStep:
    """One recorded simulator state, the actions applied from it, and what was observed there."""

    stamp: int  # simulated time, ns
    state: EnvState
    actions: list[Command] = field(default_factory=list)
    ee: np.ndarray | None = None  # recorded TCP position (base frame)
    objects: dict[str, np.ndarray] = field(default_factory=dict)  # recorded object positions (world)


@dataclass
class RecordedRun:
    path: Path
    metadata: EpisodeMetadata | None
    task: TaskSpec
    task_yaml: bytes
    attachments: dict[str, tuple[str, bytes]]
    steps: list[RecordedStep]
    robot: str

    def make_env(self) -> PandaEnv:
        return PandaEnv(self.task)

    def step_at(self, index: int) -> RecordedStep:
        if not 0 <= index < len(self.steps):
            raise NotResimulable(f"{self.path}: step {index} is outside 0..{len(self.steps) - 1}")
        return self.steps[index]


def load_run(path: str | Path) -> RecordedRun:
    """Read everything re-simulation needs from ``path``; NotResimulable says what is missing."""
    path = Path(path)
    with EpisodeReader(path) as reader:
        metadata = reader.metadata
        robot = metadata.robot if metadata else "panda"
        attachments = reader.attachments()
        if TASK_ATTACHMENT not in attachments:
            raise NotResimulable(f"{path} has no {TASK_ATTACHMENT} attachment: it was not recorded from roboreel's sim")
        topics = {t.topic for t in reader.topics()}
        states_topic, actions_topic = f"{robot}/sim_state", f"{robot}/action"
        if states_topic not in topics:
            raise NotResimulable(f"{path} has no {states_topic}: record it with the simulated robot")
        # Stamps are unique but for a reset: the state it replaced may share its stamp, and came first.
        try:
            by_stamp = {
                to_ns(m.message.timestamp): RecordedStep(to_ns(m.message.timestamp), env_state_from(m.message))
                for m in reader.messages(states_topic)
            }
        except ValueError as exc:
            raise NotResimulable(f"{path}: {states_topic}: {exc}") from exc
        steps = list(by_stamp.values())
        extra = [t for t in (actions_topic, f"{robot}/ee_pose", f"{robot}/object_states") if t in topics]
        for m in reader.messages(extra):
            step = by_stamp.get(to_ns(m.message.timestamp))
            if step is None:
                continue  # not at a control step (e.g. an action applied after the last state)
            if m.topic == actions_topic:
                step.actions.append(Command.from_action(m.message))
            elif m.topic.endswith("/ee_pose"):
                p = m.message.pose.position
                step.ee = np.array([p.x, p.y, p.z])
            else:
                step.objects = {
                    o.name: np.array([o.pose.position.x, o.pose.position.y, o.pose.position.z])
                    for o in m.message.objects
                }
    steps.sort(key=lambda s: s.stamp)
    task_yaml = attachments[TASK_ATTACHMENT][1]
    with tempfile.TemporaryDirectory() as tmp:
        task_file = Path(tmp) / TASK_ATTACHMENT
        task_file.write_bytes(task_yaml)
        task = load_task_file(task_file)
    if len(steps) < 2:
        raise NotResimulable(f"{path} has {len(steps)} simulator state(s): nothing to re-simulate")
    return RecordedRun(path, metadata, task, task_yaml, attachments, steps, robot)
