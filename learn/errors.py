"""The errors ``learn`` raises for bad input, in one place so that they can move under a common base in one line.

Each message is one line naming the thing (the setting, the file) and what to do about it;
the CLI prints it as it is.
"""

from __future__ import annotations

from roboreel.schemas.errors import RoboreelError


class ConfigError(RoboreelError, ValueError):
    """A training setting that cannot be used: unknown, of the wrong type, or out of its range. ``key`` is the
    setting's dotted name, so that the one given with ``--set`` can be quoted back."""

    def __init__(self, message: str, key: str = "") -> None:
        super().__init__(message)
        self.key = key


class CheckpointError(RoboreelError, ValueError):
    """A directory that is not a checkpoint this code can load."""


class TrainingError(RoboreelError, ValueError):
    """Training that cannot go on as configured (its loss diverged)."""


class ResultsError(RoboreelError, ValueError):
    """A lifelong results file that does not hold a run's success matrix; the message names the stage and task."""
