"""Typed settings: a frozen dataclass built from YAML or ``--set`` values, each checked against its field's type.

A config's sections are dataclasses whose type hints say what each field takes (``int``,
``float``, ``bool``, ``str``, a ``Literal`` of choices, ``tuple[...]``, ``dict[...]``, a nested
dataclass, a union of those) and whose ``bounded`` fields carry an obvious range (a step
count is at least 1, a learning rate above 0). ``build`` checks every value against both
and names the first that does not fit in one line: ``optim.steps takes an int >= 1, got -3``.
A value given on the command line arrives as ``Text``: a string field takes it as written,
any other parses it as YAML first (so ``[a, b]`` is a list and ``1e-3`` a number).
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from .errors import ConfigError


@dataclass(frozen=True)
class Range:
    """Bounds on a number, or on each number of a tuple; None where a side is open."""

    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None

    def holds(self, value: float) -> bool:
        return not (
            (self.ge is not None and value < self.ge)
            or (self.gt is not None and value <= self.gt)
            or (self.le is not None and value > self.le)
            or (self.lt is not None and value >= self.lt)
        )

    def __str__(self) -> str:
        low = f"{self.ge:g}" if self.ge is not None else f"{self.gt:g}" if self.gt is not None else None
        high = f"{self.le:g}" if self.le is not None else f"{self.lt:g}" if self.lt is not None else None
        if low is not None and high is not None:
            return f"in {'[' if self.ge is not None else '('}{low}, {high}{']' if self.le is not None else ')'}"
        if low is not None:
            return f"{'>=' if self.ge is not None else '>'} {low}"
        return f"{'<=' if self.le is not None else '<'} {high}"


def bounded(default: Any, *, ge: float | None = None, gt: float | None = None, le: float | None = None,
            lt: float | None = None) -> Any:  # fmt: skip
    """A dataclass field with a range its value (each value, for a tuple) must lie in."""
    return field(default=default, metadata={"range": Range(ge, gt, le, lt)})


@dataclass(frozen=True)
class Text:
    """A value as typed on the command line, before it is known what its field takes."""

    text: str


#: A number in scientific notation without a decimal point.
SCIENTIFIC = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


class _Mismatch(Exception):
    """A value that does not fit a type (caught and reported against the whole field)."""


def build(kind: type, data: Any, where: str = "", types_: dict[str, Any] | None = None) -> Any:
    """An instance of the dataclass ``kind`` from a mapping; ``where`` prefixes keys in errors (``optim.``) and
    ``types_`` replaces the hints of some fields (a section typed by another setting, like ``model`` by ``algo``)."""
    section = where.removesuffix(".") or "the config"
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{section} takes a mapping of settings, got {data!r}", where.removesuffix("."))
    hints = {**typing.get_type_hints(kind), **(types_ or {})}
    known = {f.name: f for f in dataclasses.fields(kind)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(
            f"unknown setting {where}{unknown[0]}; known here: {', '.join(sorted(known))}", f"{where}{unknown[0]}"
        )
    values = {name: coerce(value, hints[name], f"{where}{name}", known[name].metadata.get("range"))
              for name, value in data.items()}  # fmt: skip
    try:
        return kind(**values)
    except (TypeError, ValueError) as exc:  # a check across fields, in the dataclass's __post_init__
        key = f"{where}{exc.key}" if isinstance(exc, ConfigError) and exc.key else where.removesuffix(".")
        raise ConfigError(f"{section}: {exc}", key) from exc


def check_ranges(instance: Any) -> None:
    """The ``bounded`` fields of a dataclass built directly in code (``build`` checks them as it reads them)."""
    for f in dataclasses.fields(instance):
        bounds, value = f.metadata.get("range"), getattr(instance, f.name)
        if bounds is not None and not all(bounds.holds(v) for v in (value if isinstance(value, tuple) else (value,))):
            raise ConfigError(f"{f.name} takes values {bounds}, got {value!r}", f.name)


def coerce(value: Any, hint: Any, key: str, bounds: Range | None = None) -> Any:
    """``value`` as the type ``hint`` says (lists become tuples, ints floats), or a ConfigError naming ``key``."""
    if isinstance(value, Text):
        value = value.text if _takes_text(hint) else _parsed(value.text)
    if dataclasses.is_dataclass(hint):
        return build(hint, value, f"{key}.")
    try:
        return _convert(value, hint, bounds)
    except _Mismatch:
        raise ConfigError(f"{key} takes {describe(hint, bounds)}, got {value!r}", key) from None


def describe(hint: Any, bounds: Range | None = None) -> str:
    """What a field takes, in words: ``an int >= 1``, ``a list of strings``, ``one of gmm, deterministic``."""
    rng = f" {bounds}" if bounds else ""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is Literal:
        return f"one of {', '.join(str(a) for a in args)}"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(describe(a, bounds) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_plural(args[0])}{rng}"
        return f"a list of {len(args)} {_plural(args[0])}{rng}"
    if origin is dict:
        return f"a mapping of {_plural(args[0])} to {_plural(args[1])}"
    return {bool: "true or false", int: "an int", float: "a number", str: "a string"}.get(hint, str(hint)) + rng


def _plural(hint: Any) -> str:
    return {bool: "booleans", int: "ints", float: "numbers", str: "strings"}.get(hint, describe(hint))


def _convert(value: Any, hint: Any, bounds: Range | None) -> Any:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is Any:
        return value
    if origin is Literal:
        if value in args:
            return value
        raise _Mismatch
    if origin in (typing.Union, types.UnionType):
        for option in args:
            try:
                return _convert(value, option, bounds)
            except _Mismatch:
                pass
        raise _Mismatch
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise _Mismatch
        items = args[:1] * len(value) if len(args) == 2 and args[1] is Ellipsis else args
        if len(items) != len(value):
            raise _Mismatch
        return tuple(_convert(v, t, bounds) for v, t in zip(value, items, strict=True))
    if origin is dict:
        if not isinstance(value, dict):
            raise _Mismatch
        return {_convert(k, args[0], None): _convert(v, args[1], None) for k, v in value.items()}
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise _Mismatch
    if hint is float and isinstance(value, str) and SCIENTIFIC.fullmatch(value):
        value = float(value)  # YAML 1.1 (PyYAML) reads 1e-4 as a string: it wants 1.0e-4
    if hint in (int, float):
        if isinstance(value, bool) or not isinstance(value, int | float) or (hint is int and isinstance(value, float)):
            raise _Mismatch
        if bounds is not None and not bounds.holds(value):
            raise _Mismatch
        return hint(value)
    if hint is str:
        if isinstance(value, str):
            return value
        raise _Mismatch
    raise TypeError(f"settings cannot hold a {hint}")  # a field type this module was not taught: a bug


def _takes_text(hint: Any) -> bool:
    """Whether a command-line value is the field's value as written (a string, or a choice of strings)."""
    if hint is str:
        return True
    return typing.get_origin(hint) is Literal and all(isinstance(a, str) for a in typing.get_args(hint))


def _parsed(text: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text  # then it fits no typed field, and the error shows it as written


def shorthand(data: dict) -> dict:
    """``data: DIR`` for ``data: {episodes: DIR}``."""
    if isinstance(data.get("data"), str | list):
        return {**data, "data": {"episodes": data["data"]}}
    return data


def _assign(data: dict, keys: list[str], value: Text, item: str) -> None:
    for depth, key in enumerate(keys[:-1]):
        if data.get(key) is None:
            data[key] = {}
        data = data[key]
        if not isinstance(data, dict):
            raise ConfigError(f"--set {item}: {'.'.join(keys[: depth + 1])} is a setting, not a section of them")
    data[keys[-1]] = value


def load_yaml(kind: type, path: str | Path, overrides: Sequence[str] = ()) -> Any:
    """``kind.from_dict`` of the YAML file at ``path`` with ``--set key=value`` ``overrides`` applied (``data=DIR``
    sets the data section's episodes, keeping the rest); an error names the file, or the ``--set`` that gave the
    value."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"config {path}: {exc}") from exc
    given = {}  # dotted key -> the --set that gave it
    if not isinstance(data, dict):
        raise ConfigError(f"config {path}: a config is a mapping of settings, got {data!r}")
    data = shorthand(data)
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set {item!r}: write key=value, e.g. optim.steps=500")
        if key == "data":
            key = "data.episodes"  # --set data=DIR keeps the rest of the dataset settings
        _assign(data, key.split("."), Text(value), item)
        given[key] = item
    try:
        return kind.from_dict(data)
    except ConfigError as exc:
        item = given.get(exc.key)
        raise ConfigError(f"--set {item}: {exc}" if item else f"config {path}: {exc}", exc.key) from None
