"""Our own task format, in YAML or TOML, and ``load_task_file``, the one entry point for every task file.

BDDL is LIBERO's format and we read it as it is; new tasks are easier to write, review and
diff as plain data, and a task spec travels in each simulated episode as a YAML attachment
(ARCHITECTURE.md section 4). The format mirrors ``TaskSpec`` field by field::

    name: bowl_on_plate
    language: put the bowl on the plate
    fixtures: {kitchen_table: kitchen_table}          # name: category
    objects: {akita_black_bowl_1: akita_black_bowl}   # optional
    objects_of_interest: [akita_black_bowl_1]         # optional
    regions:                                          # optional; full name <target>_<local name>
      plate_init_region: {target: kitchen_table, ranges: [[x_min, y_min, x_max, y_max]], yaw: [[min, max]]}
      top_region: [{target: wooden_cabinet_1}, {target: wine_rack_1}]   # one local name under several targets
    init: ["On(akita_black_bowl_1, kitchen_table_plate_init_region)"]   # optional
    goal: ["On(akita_black_bowl_1, plate_1)"]
    extra: {key: value}                               # optional, free-form strings
    plan: ["TurnOn(flat_stove_1)", ...]               # optional: the scripted expert's steps (default: the goal)

The dict is checked by ``bddl.build_task``, the same checks BDDL files pass, so a task
means the same whichever format it is written in.
"""

from __future__ import annotations

import re
import tomllib
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from roboreel.control.tasks.bddl import WrittenPredicate, build_task, load_bddl, make_region, read_task_text
from roboreel.control.tasks.spec import Entity, Region, TaskSpec, TaskSpecError

_FIELDS = (
    "name",
    "language",
    "fixtures",
    "objects",
    "objects_of_interest",
    "regions",
    "init",
    "goal",
    "extra",
    "robot_x",
    "plan",
)
_REQUIRED = ("name", "language", "fixtures", "goal")
_REGION_FIELDS = ("target", "ranges", "yaw")
_PREDICATE = re.compile(r"\s*(?P<name>\w+)\s*\((?P<args>[^()]*)\)\s*")
_ARGUMENT = re.compile(r"[^\s,()]+")


def task_to_dict(spec: TaskSpec) -> dict[str, Any]:
    """``spec`` in our format, as plain dicts, lists, strings and floats; ``source`` is left out."""
    data: dict[str, Any] = {
        "name": spec.name,
        "language": spec.language,
        "fixtures": _entity_dict(spec.fixtures, "fixture"),
        "objects": _entity_dict(spec.objects, "object"),
        "objects_of_interest": list(spec.objects_of_interest),
        "regions": _regions_dict(spec.regions),
        "init": [str(p) for p in spec.init],
        "goal": [str(p) for p in spec.goal],
    }
    if spec.extra:
        data["extra"] = dict(spec.extra)
    if spec.robot_x is not None:
        data["robot_x"] = spec.robot_x
    if spec.plan:
        data["plan"] = [str(p) for p in spec.plan]
    return data


def task_from_dict(data: dict[str, Any], source: str) -> TaskSpec:
    """The task ``data`` describes (our format); any problem is a ``TaskSpecError`` naming the field and ``source``."""
    if not isinstance(data, dict):
        raise TaskSpecError(f"{source}: a task holds a mapping of fields, got {_kind(data)}")
    unknown = [key for key in data if key not in _FIELDS]
    if unknown:
        raise TaskSpecError(f"{source}: unknown field {unknown[0]!r}; fields are {', '.join(_FIELDS)}")
    missing = [key for key in _REQUIRED if key not in data]
    if missing:
        raise TaskSpecError(f"{source}: missing required field {', '.join(repr(key) for key in missing)}")
    return build_task(
        name=_string(data["name"], "name", source),
        language=_string(data["language"], "language", source),
        fixtures=_entities(data["fixtures"], "fixtures", source),
        objects=_entities(data.get("objects", {}), "objects", source),
        regions=_regions(data.get("regions", {}), source),
        objects_of_interest=_strings(data.get("objects_of_interest", []), "objects_of_interest", source),
        init=_predicates(data.get("init", []), "init", source),
        goal=_predicates(data["goal"], "goal", source),
        source=source,
        extra=_string_mapping(data.get("extra", {}), "extra", source),
        robot_x=_number(data["robot_x"], "robot_x", source) if "robot_x" in data else None,
        plan=_predicates(data.get("plan", []), "plan", source),
    )


def dump_yaml(spec: TaskSpec) -> str:
    """``spec`` as a YAML task file that ``load_task_file`` reads back to an equal spec (apart from ``source``)."""
    return yaml.dump(task_to_dict(spec), Dumper=_Dumper, sort_keys=False, allow_unicode=True)


def load_task_file(path: str | Path) -> TaskSpec:
    """The task in a ``.bddl``, ``.yaml``/``.yml`` or ``.toml`` file, chosen by its suffix."""
    path = Path(path)
    loader = _LOADERS.get(path.suffix.lower())
    if loader is None:
        raise TaskSpecError(
            f"{path}: unsupported task file suffix {path.suffix!r}; supported suffixes: {', '.join(_LOADERS)}"
        )
    return loader(path)


def _load_yaml(path: Path) -> TaskSpec:
    try:
        data = yaml.safe_load(read_task_text(path))
    except yaml.YAMLError as error:
        raise TaskSpecError(f"{path}: not valid YAML: {error}") from None
    return task_from_dict(data, str(path))


def _load_toml(path: Path) -> TaskSpec:
    try:
        data = tomllib.loads(read_task_text(path))
    except tomllib.TOMLDecodeError as error:
        raise TaskSpecError(f"{path}: not valid TOML: {error}") from None
    return task_from_dict(data, str(path))


_LOADERS: dict[str, Callable[[Path], TaskSpec]] = {
    ".bddl": load_bddl,
    ".yaml": _load_yaml,
    ".yml": _load_yaml,
    ".toml": _load_toml,
}


class _Dumper(yaml.SafeDumper):
    """Block style throughout, except lists of numbers (ranges, yaw), which read best on one line."""


def _represent_list(dumper: yaml.SafeDumper, data: list[Any]) -> yaml.SequenceNode:
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=_numeric(data))


def _numeric(value: object) -> bool:
    return isinstance(value, int | float) or (isinstance(value, list) and all(_numeric(item) for item in value))


_Dumper.add_representer(list, _represent_list)


# --- writing -------------------------------------------------------------------------------------------------------


def _entity_dict(entities: tuple[Entity, ...], kind: str) -> dict[str, str]:
    return _unique_keys([(e.name, e.category) for e in entities], kind)


def _region_dict(region: Region) -> dict[str, Any]:
    data: dict[str, Any] = {"target": region.target}
    if region.ranges:
        data["ranges"] = [list(row) for row in region.ranges]
    if region.yaw_ranges:
        data["yaw"] = [list(row) for row in region.yaw_ranges]
    return data


def _regions_dict(regions: tuple[Region, ...]) -> dict[str, Any]:
    """Regions keyed by local name; a local name used under several targets holds the list of them."""
    grouped: dict[str, list[dict[str, Any]]] = {}
    for region in regions:
        grouped.setdefault(region.local_name, []).append(_region_dict(region))
    return {name: rows[0] if len(rows) == 1 else rows for name, rows in grouped.items()}


def _unique_keys(pairs: list[tuple[str, Any]], kind: str) -> dict[str, Any]:
    """A mapping of ``pairs``; a repeated key would be lost, so it is an error."""
    mapping = dict(pairs)
    if len(mapping) != len(pairs):
        repeated = next(key for key, count in Counter(key for key, _ in pairs).items() if count > 1)
        raise TaskSpecError(f"two {kind}s are named {repeated!r}; the task format keys them by name")
    return mapping


# --- reading and type checks ---------------------------------------------------------------------------------------


def _entities(value: object, field: str, source: str) -> list[Entity]:
    return [Entity(name, category) for name, category in _string_mapping(value, field, source).items()]


def _regions(value: object, source: str) -> list[Region]:
    regions = []
    for local_name, entries in _mapping(value, "regions", source).items():
        many = isinstance(entries, list)
        for index, fields in enumerate(entries if many else [entries]):
            field = f"regions.{local_name}[{index}]" if many else f"regions.{local_name}"
            regions.append(_region(local_name, _mapping(fields, field, source), field, source))
    return regions


def _region(local_name: object, fields: dict[Any, Any], field: str, source: str) -> Region:
    unknown = [key for key in fields if key not in _REGION_FIELDS]
    if unknown or "target" not in fields:
        raise TaskSpecError(
            f"{source}: field {field!r} needs 'target' and may have 'ranges' and 'yaw', got {', '.join(fields)}"
        )
    return make_region(
        target=_string(fields["target"], f"{field}.target", source),
        local_name=_string(local_name, f"{field} (its name)", source),
        ranges=_rows(fields.get("ranges", []), 4, f"{field}.ranges", source),
        yaw_ranges=_rows(fields.get("yaw", []), 2, f"{field}.yaw", source),
    )


def _rows(value: object, width: int, field: str, source: str) -> list[tuple[float, ...]]:
    rows = _list(value, field, source)
    for index, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != width:
            raise TaskSpecError(f"{source}: field '{field}[{index}]' must be a list of {width} numbers, got {row!r}")
    return [tuple(_number(x, f"{field}[{i}]", source) for x in row) for i, row in enumerate(rows)]


def _predicates(value: object, field: str, source: str) -> list[WrittenPredicate]:
    return [_predicate(text, f"{field}[{index}]", source) for index, text in enumerate(_strings(value, field, source))]


def _predicate(text: str, field: str, source: str) -> WrittenPredicate:
    """Parse ``"Name(arg, arg)"``; checking the name, arity and arguments is ``build_task``'s job."""
    match = _PREDICATE.fullmatch(text)
    args = _arguments(match["args"]) if match else None
    if match is None or args is None:
        raise TaskSpecError(f"{source}: field {field!r} is {text!r}; write a predicate as Name(arg, ...)")
    return WrittenPredicate(match["name"], args, f"{source}: field {field!r}")


def _arguments(text: str) -> tuple[str, ...] | None:
    """The comma-separated names in ``text`` (none for blank text); ``None`` if one is empty or not a name."""
    args = tuple(arg.strip() for arg in text.split(",")) if text.strip() else ()
    return args if all(_ARGUMENT.fullmatch(arg) for arg in args) else None


def _mapping(value: object, field: str, source: str) -> dict[Any, Any]:
    if not isinstance(value, dict):
        raise TaskSpecError(f"{source}: field {field!r} must be a mapping, got {_kind(value)}")
    return value


def _list(value: object, field: str, source: str) -> list[Any]:
    if not isinstance(value, list):
        raise TaskSpecError(f"{source}: field {field!r} must be a list, got {_kind(value)}")
    return value


def _string(value: object, field: str, source: str) -> str:
    if not isinstance(value, str):
        raise TaskSpecError(f"{source}: field {field!r} must be a string, got {_kind(value)}")
    return value


def _number(value: object, field: str, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TaskSpecError(f"{source}: field {field!r} must hold numbers, got {_kind(value)}")
    return float(value)


def _strings(value: object, field: str, source: str) -> list[str]:
    return [_string(item, f"{field}[{index}]", source) for index, item in enumerate(_list(value, field, source))]


def _string_mapping(value: object, field: str, source: str) -> dict[str, str]:
    return {
        _string(key, f"{field} (a key)", source): _string(item, f"{field}.{key}", source)
        for key, item in _mapping(value, field, source).items()
    }


def _kind(value: object) -> str:
    return f"{type(value).__name__} {value!r}"
