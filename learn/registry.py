"""Learning algorithms by name: what the trainer, checkpoints and acting know of a learner, and nothing more.

An algorithm is a subclass of ``Algorithm`` with a ``name`` (what a training config's
``algo:`` says), a ``config`` dataclass (what its ``model:`` section is read as, typed and
range-checked like every setting), ``build`` (the trainable module for the data's shapes)
and ``actor`` (a loaded checkpoint as the robot loop drives it). ``@register`` adds it; the
built-in ones are the packages beside this module, found by looking, not by a list::

    @register
    class MyAlgo(Algorithm):
        name = "my_algo"
        config = MyConfig

        def build(self, config, shapes): ...  # -> nn.Module whose forward(batch) gives {"loss": ..., ...}
        def actor(self, checkpoint): ...  # -> learn.acting.Actor

The trainer's contract with what ``build`` returns is one ``nn.Module`` (a hierarchical
learner holds its meta-controller and per-skill policies as submodules) whose
``forward(batch)`` returns named scalar losses: it minimises ``"loss"`` with one optimizer
over the module's parameters and draws every term as a curve. The checkpoint stores the
module's ``state_dict``, and loading builds it again through ``build`` from the recorded
config and shapes, so an algorithm never writes files of its own.
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, TypeVar

from .errors import ConfigError

if TYPE_CHECKING:
    from torch import nn

    from .acting import Actor
    from .checkpoint import Checkpoint
    from .config import TrainConfig


@dataclass(frozen=True)
class Shapes:
    """What a model is built for, read off the data and recorded with the checkpoint."""

    low_dims: dict[str, int]  # obs key (without ``obs/``) -> its size
    cameras: tuple[str, ...]
    action_dim: int
    language_dim: int = 0  # the instruction vector's size; 0 without language conditioning
    skills: int = 0  # the skills the steps are labelled with (``data.skills``); 0 without
    #: with skills, the distinct language instructions of the episodes (their tasks), sorted: a hierarchical learner
    #: may keep a planner per task (BUDS's meta-controller), which a batch's ``instruction`` indexes
    instructions: tuple[str, ...] = ()


class Algorithm:
    name: ClassVar[str]
    config: ClassVar[type]  # the frozen dataclass of the ``model:`` section

    def build(self, config: TrainConfig, shapes: Shapes) -> nn.Module:
        """The trainable module, freshly initialised (from torch's seeded generator)."""
        raise NotImplementedError

    def actor(self, checkpoint: Checkpoint) -> Actor:
        """The loaded checkpoint as an actor: it keeps its own history and normalisation."""
        raise NotImplementedError


#: name -> the algorithm, one instance each.
ALGORITHMS: dict[str, Algorithm] = {}

A = TypeVar("A", bound=type[Algorithm])


def register(algorithm: A) -> A:
    """Class decorator: make ``algorithm`` trainable and loadable under its ``name``."""
    held = ALGORITHMS.get(algorithm.name)
    if held is not None and type(held).__qualname__ != algorithm.__qualname__:
        raise ValueError(f"two algorithms are named {algorithm.name!r}: {type(held).__qualname__} and "
                         f"{algorithm.__qualname__}; rename one")  # fmt: skip
    ALGORITHMS[algorithm.name] = algorithm()
    return algorithm


def get_algorithm(name: str) -> Algorithm:
    _load_builtin()
    if name not in ALGORITHMS:
        raise ConfigError(f"unknown algorithm {name!r}; known: {', '.join(algorithm_names())}", "algo")
    return ALGORITHMS[name]


def algorithm_names() -> list[str]:
    _load_builtin()
    return sorted(ALGORITHMS)


def _load_builtin() -> None:
    """Import every algorithm package of ``learn.algos`` (each registers itself); by name, so that this module
    imports no algorithm and every algorithm imports this one."""
    package = f"{__name__.rpartition('.')[0]}.algos"
    for module in pkgutil.iter_modules(importlib.import_module(package).__path__):
        if module.ispkg:
            importlib.import_module(f"{package}.{module.name}")
