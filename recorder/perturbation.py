"""Noise on the executed command, the operator's own command kept as the label (DART, Laskey et al. 2017).

An expert that never errs records demonstrations along one path per seed: a policy trained
on them has never seen the expert bring the robot back, and once it drifts off that path it
does not know the way (measured in ``experiments/results/bc_lowdim.md``: demonstrations
recorded in exact lock-step trained BC-RNN to 20-48% where slightly lagged ones gave 88-90%).
DART injects noise into what the robot executes while the operator, closed-loop, corrects
it; the recording keeps both: ``<robot>/action`` is what the robot applied (so re-simulation
stays exact) and ``teleop/action`` is what the operator asked for, which training takes as
the label (``learn/data/align.py``).

The noise is an Ornstein-Uhlenbeck process per component: stationary standard deviation
``position`` (m) on an ``ee_delta``'s translation and ``rotation`` (rad) on its rotation
vector, ``correlation`` the share of the last step's noise each step keeps (0: white noise,
which the servos mostly filter out; near 1: slow drifts the operator has to correct). The
gripper is never perturbed: a gripper that opens by chance drops the object, which is a
different lesson from coming back to the path. Each episode's noise is seeded by its seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..schemas.command import Command
from ..schemas.errors import RoboreelError

#: The only space perturbed: a delta's components are in metres and radians, each step on its own scale.
PERTURBED_SPACE = "ee_delta"


class PerturbationError(RoboreelError, ValueError):
    """Perturbation settings out of range, or a command in a space that cannot be perturbed."""


@dataclass(frozen=True)
class Perturbation:
    position: float = 0.0  # m, stationary standard deviation on an ee_delta's translation
    rotation: float = 0.0  # rad, on its rotation vector
    correlation: float = 0.0  # in [0, 1): the share of the previous step's noise kept

    def __post_init__(self) -> None:
        if not (np.isfinite(self.position) and self.position >= 0):
            raise PerturbationError(f"--perturb-position takes metres >= 0, got {self.position}")
        if not (np.isfinite(self.rotation) and self.rotation >= 0):
            raise PerturbationError(f"--perturb-rotation takes radians >= 0, got {self.rotation}")
        if not 0.0 <= self.correlation < 1.0:
            raise PerturbationError(f"--perturb-correlation takes a value in [0, 1), got {self.correlation}")

    @property
    def active(self) -> bool:
        return self.position > 0 or self.rotation > 0

    def describe(self) -> str:
        """The settings as written into an episode's metadata (``extra["perturbation"]``)."""
        return f"ou position={self.position:g} m rotation={self.rotation:g} rad correlation={self.correlation:g}"


class Perturber:
    """One episode's noise: ``apply`` turns each of the operator's commands into the one the robot executes."""

    def __init__(self, perturbation: Perturbation, seed: int) -> None:
        self.perturbation = perturbation
        # Its own stream, apart from the expert's and the robot's seeds: the same seed perturbs the same way.
        self._rng = np.random.default_rng([seed, 0xDA127])
        self._noise = np.zeros(6)
        self._scale = np.repeat([perturbation.position, perturbation.rotation], 3)

    def apply(self, command: Command) -> Command:
        if command.space != PERTURBED_SPACE:
            raise PerturbationError(
                f"the operator sent a {command.space} command; only {PERTURBED_SPACE} commands can be perturbed: "
                "record without --perturb-*"
            )
        rho = self.perturbation.correlation
        innovation = self._rng.standard_normal(6) * self._scale * np.sqrt(1.0 - rho * rho)
        self._noise = rho * self._noise + innovation
        return Command(command.space, np.asarray(command.values, dtype=float) + self._noise, command.gripper)
