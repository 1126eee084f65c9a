"""Each step of an episode labelled with the skill it belongs to and its subgoal, from a skills sidecar.

A hierarchical learner (HBC, BUDS) is trained on segments: the expert's phases
(``<episode>.skills-expert.mcap``, written as the scripted expert recorded) or a discovery
run's (``reel discover``). A step belongs to the segment whose start stamp is the latest at or
before its observation; its subgoal is the state ``horizon`` steps on, or the segment's last
step if that comes first (the dissertation's min(t + 30, end of segment)).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from roboreel.schemas import skills

from .align import DatasetError


def skill_labels(episode: Path, stamps: np.ndarray, source: str, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """(skill index, subgoal step) for each step of ``episode`` whose observations are at ``stamps``."""
    sidecar = skills.sidecar_path(episode, source)
    if not sidecar.exists():
        fix = ("record it with `reel record --device scripted`" if source == skills.EXPERT
               else f"run `reel discover {episode.parent} --config ...` (its id is {source})")  # fmt: skip
        raise DatasetError(f"{episode}: no skills sidecar {sidecar.name} for data.skills={source}; {fix}")
    segments = skills.read_segments(sidecar)
    if not segments:
        raise DatasetError(f"{sidecar}: no segments; write it again")
    starts = np.array([s.start_ns for s in segments], dtype=np.int64)
    segment = np.clip(np.searchsorted(starts, stamps, side="right") - 1, 0, None)
    first_step = np.searchsorted(stamps, starts, side="left")  # where each segment's steps begin
    last_step = np.append(first_step[1:], len(stamps)) - 1
    steps = np.arange(len(stamps))
    subgoal = np.minimum(steps + horizon, np.maximum(last_step[segment], steps))
    index = np.array([s.skill_index for s in segments], dtype=np.int64)[segment]
    return index, subgoal.astype(np.int64)
