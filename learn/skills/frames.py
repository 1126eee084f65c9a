"""Camera frames of recorded demonstrations, rendered again from their simulator states, for image features.

A demonstration recorded without cameras (the low-dimensional default) still holds the full
simulator state of every control step (``<robot>/sim_state``), and that state renders the
scene exactly as a camera would have seen it then. So image features for discovery need no
re-recording: each ``stride``-th step is restored and rendered (``stride`` = a leaf of the
agglomeration renders one frame per leaf; Mesa renders a 64 x 64 frame in about 10 ms here).
The frames are kept beside the decoded-episode cache, named by the episode's content and the
rendering settings, so a second discovery renders nothing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from roboreel.control.debugger.recorded import NotResimulable, load_run
from roboreel.control.env import EnvConfig, PandaEnv

from ..data.align import DatasetError
from ..data.cache import content_hash


def frame_steps(steps: int, stride: int) -> np.ndarray:
    """The steps a demonstration of ``steps`` is rendered at: every ``stride``-th, from the first."""
    return np.arange(0, steps, stride)


def held(values: np.ndarray, steps: int, stride: int) -> np.ndarray:
    """Per-step rows from rows at ``frame_steps``: each step takes the latest rendered one."""
    return values[np.arange(steps) // stride]


def rendered_frames(
    path: Path, stamps: np.ndarray, cameras: tuple[str, ...], size: int, stride: int, cache: Path
) -> dict[str, np.ndarray]:
    """camera -> (frames, size, size, 3) uint8 at ``frame_steps`` of the demonstration whose observations are at
    ``stamps``."""
    kept = cache / f"frames-{content_hash(path)}-{'-'.join(cameras)}-{size}-{stride}.npz"
    if kept.exists():
        with np.load(kept) as saved:
            return {camera: saved[camera] for camera in cameras}
    try:
        run = load_run(path)
    except NotResimulable as exc:
        raise DatasetError(f"{exc}; image features are rendered from the simulator's states") from exc
    states = {step.stamp: step.state for step in run.steps}
    env = PandaEnv(run.task, EnvConfig(cameras=cameras, image_size=size))
    frames: dict[str, list[np.ndarray]] = {camera: [] for camera in cameras}
    try:
        for step in frame_steps(len(stamps), stride):
            state = states.get(int(stamps[step]))
            if state is None:
                raise DatasetError(f"{path}: no simulator state at the observation of step {step}; record it again")
            env.set_state(state)
            for camera in cameras:
                frames[camera].append(env.render(camera).rgb)
    finally:
        env.close()
    out = {camera: np.stack(rows) for camera, rows in frames.items()}
    cache.mkdir(parents=True, exist_ok=True)
    partial = kept.with_suffix(".part.npz")
    np.savez(partial, **out)
    partial.replace(kept)
    return out
