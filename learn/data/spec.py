"""What a dataset is made of: which episodes, which observations and actions, over how many steps.

A typed dataclass, loadable from YAML (the ``data:`` section of a training config) and
overridable key by key, so a run names its data exactly and the cache knows what to decode.
``episodes`` is one directory or a list of them: a multi-task dataset may be one folder
holding episodes of several tasks or one folder per task (``where`` selects in each).
A dataset holding a corrupt or unreadable file is refused unless ``skip_corrupt`` says to build
from the rest (``learn.data.dataset.episode_index``).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..errors import ConfigError
from ..settings import bounded, build, check_ranges

#: Low-dimensional observation keys and where each comes from (``<robot>/<topic>``).
LOW_DIM_KEYS = {
    "joint_pos": "joint_states",  # arm joint positions
    "gripper": "gripper",  # finger positions
    "ee_pos": "ee_pose",  # TCP position, base frame
    "ee_quat": "ee_pose",  # TCP orientation (w, x, y, z)
    "objects": "object_states",  # every object's position and orientation (x, y, z, qw, qx, qy, qz), by name
    "objects_rel": "object_states",  # every object's position from the TCP, by name (``features.py``)
    "articulations": "object_states",  # every articulation's joint value (a knob's angle), by part and name
}


@dataclass(frozen=True)
class DatasetSpec:
    episodes: str | tuple[str, ...]  # a dataset directory, or several
    where: str = "outcome = 'success'"  # SQL over the index (`reel ls` columns); "" takes every episode
    robot: str = "panda"
    obs_keys: tuple[str, ...] = ("joint_pos", "gripper", "ee_pos", "ee_quat", "objects")
    cameras: tuple[str, ...] = ()  # image observations, by camera name
    image_size: int = bounded(84, ge=1)
    history: int = bounded(1, ge=1)  # observation frames per sample, the newest last
    horizon: int = bounded(1, ge=1)  # future actions per sample, the current first
    control_hz: float = bounded(20.0, gt=0)
    val_fraction: float = bounded(0.1, ge=0, lt=1)
    seed: int = 0
    skip_corrupt: bool = False  # build from the rest of a dataset with corrupt or unreadable files (`--skip-corrupt`)
    #: the skills sidecar (``<episode>.skills-<source>.mcap``) that labels each step with its skill and subgoal, for
    #: hierarchical learners: ``expert`` (the scripted expert's phases) or a ``reel discover`` run's id; "": none
    skills: str = ""
    subgoal_horizon: int = bounded(30, ge=1)  # steps: a step's subgoal is the state this far on, within its segment
    extra: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unknown = [k for k in self.obs_keys if k not in LOW_DIM_KEYS]
        if unknown:
            raise ConfigError(f"unknown observation keys {unknown}; known: {', '.join(LOW_DIM_KEYS)}", "obs_keys")
        check_ranges(self)

    @property
    def directories(self) -> tuple[Path, ...]:
        return tuple(Path(d) for d in ((self.episodes,) if isinstance(self.episodes, str) else self.episodes))

    @classmethod
    def from_dict(cls, data: dict) -> DatasetSpec:
        return build(cls, data, "data.")

    def decoding_key(self) -> str:
        """What decoding depends on (not the split or the windowing): part of every cache entry's name."""
        decoding = {
            k: v for k, v in asdict(self).items() if k in ("robot", "obs_keys", "cameras", "image_size", "control_hz")
        }
        return hashlib.blake2b(json.dumps(decoding, sort_keys=True).encode(), digest_size=8).hexdigest()
