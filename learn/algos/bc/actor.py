"""The BC family acting: a window of the latest ``history`` frames, normalised as in training, and the instruction.

The window starts filled with the episode's first frame (robomimic's padding, as the dataset
pads the start of an episode); the instruction given at ``reset`` is encoded once with the
checkpoint's text encoder and handed with every window.
"""

from __future__ import annotations

import collections

import numpy as np
import torch

from ...acting import ACTION_SPACE, PolicyStep
from ...checkpoint import Checkpoint
from ...data.language import text_encoder
from ...errors import ConfigError


class WindowActor:
    action_space = ACTION_SPACE

    def __init__(self, checkpoint: Checkpoint) -> None:
        self.checkpoint = checkpoint
        self.spec = checkpoint.config.data
        self.history: collections.deque = collections.deque(maxlen=self.spec.history)
        self.text = text_encoder(checkpoint.config.language)
        self.language: torch.Tensor | None = None

    def reset(self, language: str = "") -> None:
        self.history.clear()
        if self.text is not None:
            if not language.strip():
                raise ConfigError("this policy is conditioned on the task's language instruction: give it at reset")
            self.language = torch.from_numpy(self.text.encode([language]))

    def _instruction(self) -> torch.Tensor:
        if self.language is None:
            raise ConfigError("this policy is conditioned on the task's language instruction: reset(it) first")
        return self.language

    def _normalised(self, frame: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = {}
        for key in self.checkpoint.shapes.low_dims:
            value = np.asarray(frame[f"obs/{key}"], dtype=np.float64)
            out[f"obs/{key}"] = self.checkpoint.stats.normalize(f"obs/{key}", value)
        for camera in self.checkpoint.shapes.cameras:
            out[f"image/{camera}"] = np.asarray(frame[f"image/{camera}"]).transpose(2, 0, 1)
        return out

    def _window(self, frame: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
        """``frame`` added to the history, and the window ending with it as a batch of one."""
        self.history.append(self._normalised(frame))
        window = [self.history[0]] * (self.spec.history - len(self.history)) + list(self.history)
        batch = {k: torch.from_numpy(np.stack([f[k] for f in window]))[None] for k in window[0]}
        if self.text is not None:
            batch["language"] = self._instruction()
        return batch

    def _action(self, batch: dict[str, torch.Tensor]) -> np.ndarray:
        action = self.checkpoint.stats.denormalize("action", self.checkpoint.model.act(batch)[0].numpy())
        return np.asarray(action, dtype=float)

    @torch.no_grad()
    def act(self, frame: dict[str, np.ndarray]) -> PolicyStep:
        return PolicyStep(self._action(self._window(frame)))
