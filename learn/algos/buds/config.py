"""BUDS's settings: each skill's policy (BC-RNN's, with a subgoal encoder and input noise) and the meta-controller
(a conditional VAE over the skill and the subgoal)."""

from __future__ import annotations

from dataclasses import dataclass

from ...settings import bounded
from ..bc_rnn.config import BCRNNConfig


@dataclass(frozen=True)
class BUDSConfig(BCRNNConfig):
    goal_hidden: tuple[int, ...] = bounded((64,), ge=1)  # each skill's subgoal encoder: the subgoal state -> omega
    goal_latent: int = bounded(32, ge=1)  # omega's size
    #: std of the Gaussian noise on every input a skill's policy is trained on, the observations and the subgoal
    #: state (normalised units; the dissertation's 0.1): it acts on the meta-controller's subgoal and must not
    #: rely on its exactness
    input_noise: float = bounded(0.1, ge=0)
    meta_hidden: tuple[int, ...] = bounded((256, 256), ge=1)  # the meta-controller's MLPs
    meta_latent: int = bounded(16, ge=1)  # the size of the meta-controller's z
    kl_weight: float = bounded(0.01, ge=0)  # of the meta-controller's KL term (the dissertation's 0.01)
    meta_every: int = bounded(5, ge=1)  # control steps between the meta-controller's picks: 4 Hz at 20 Hz
    skill_weight: float = bounded(1.0, ge=0)  # of the meta-controller's cross-entropy on the skill
    subgoal_weight: float = bounded(1.0, ge=0)  # of the meta-controller's squared error on omega
