"""What a task is, independent of the file format it came from.

A task spec (LIBERO's model, ARCHITECTURE.md section 5) names the fixtures and objects of a
scene, the regions where they start (boxes on a target's top surface, with yaw ranges)
or that they define (a cabinet's ``top_region``), the objects of interest, the
predicates that must hold after a reset, and the goal: a conjunction of predicates.
Loaders (``bddl``, ``loader``) produce it; the scene builder, the init sampler and the
predicate evaluator consume it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from roboreel.schemas.errors import RoboreelError

#: Canonical predicate names; parsers map any capitalisation (``turnon``, ``Turnon``) to these.
PREDICATES = ("On", "In", "Open", "Close", "TurnOn", "TurnOff", "Up")


class TaskSpecError(RoboreelError, ValueError):
    """A task spec that cannot be used; the message names the file, the line or entity, and the fix."""


@dataclass(frozen=True)
class Entity:
    """A fixture or an object instance, e.g. ``Entity("plate_1", "plate")``."""

    name: str
    category: str


@dataclass(frozen=True)
class Region:
    """A named region.

    ``name`` is the full name predicates use: ``<target>_<local name>``, e.g.
    ``kitchen_table_plate_init_region`` or ``wooden_cabinet_1_top_region``.
    ``ranges`` are (x_min, y_min, x_max, y_max) boxes in metres in the target's frame,
    relative to the centre of its top surface; empty for regions the target defines
    itself (cabinet drawers, a stove's cook region), whose geometry the object library
    knows. ``yaw_ranges`` are (min, max) radians.
    """

    name: str
    target: str
    local_name: str
    ranges: tuple[tuple[float, float, float, float], ...] = ()
    yaw_ranges: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class Predicate:
    name: str  # one of PREDICATES
    args: tuple[str, ...]

    def __str__(self) -> str:
        return f"{self.name}({', '.join(self.args)})"


@dataclass(frozen=True)
class TaskSpec:
    name: str
    language: str
    fixtures: tuple[Entity, ...]
    objects: tuple[Entity, ...]
    regions: tuple[Region, ...] = ()
    objects_of_interest: tuple[str, ...] = ()
    init: tuple[Predicate, ...] = ()
    goal: tuple[Predicate, ...] = ()
    source: str = ""  # where it was loaded from (file path or "builtin")
    extra: dict[str, str] = field(default_factory=dict)
    #: The robot base's x (m) from the main table's centre; None: the scene's default. LIBERO's files are laid
    #: out for LIBERO's robot placement, which stands 10 cm further back than ours.
    robot_x: float | None = None
    #: The scripted expert's sequence, for a goal that is a final state reached through steps (``kitchen``: the
    #: stove is off at the end, but it was on while the pot cooked); empty: the goal's predicates in order.
    plan: tuple[Predicate, ...] = ()

    @property
    def entities(self) -> tuple[Entity, ...]:
        return self.fixtures + self.objects

    def entity(self, name: str) -> Entity:
        for entity in self.entities:
            if entity.name == name:
                return entity
        raise TaskSpecError(f"task {self.name!r} has no fixture or object {name!r}")

    def region(self, name: str) -> Region:
        for region in self.regions:
            if region.name == name:
                return region
        raise TaskSpecError(f"task {self.name!r} has no region {name!r}")
