"""Finding a task by name or by file: the one lookup every command uses.

A name is a built-in task (``pick_place_cube``, ``suite_goal/put_bowl_on_plate``), a LIBERO task
(``libero_goal/put_the_bowl_on_the_plate``, its file found by ``libero``) or a task file's path; a suite is one of
ours (``suite_goal``, ``suite_object``) or one of LIBERO's five.
"""

from __future__ import annotations

from pathlib import Path

from . import libero
from .builtin import BUILTIN, SUITES
from .spec import TaskSpec, TaskSpecError

TASK_FILE_SUFFIXES = (".bddl", ".yaml", ".yml", ".toml")
#: Every suite a command accepts: ours, then LIBERO's.
SUITE_NAMES: tuple[str, ...] = (*SUITES, *libero.SUITES)


def task_names() -> list[str]:
    return list(BUILTIN)


def get_task(name_or_path: str | Path) -> TaskSpec:
    """A built-in task by name, a LIBERO task by ``<suite>/<task>``, or a task file (BDDL, YAML, TOML) by path."""
    key = str(name_or_path)
    if key in BUILTIN:
        return BUILTIN[key]()
    if key.endswith(TASK_FILE_SUFFIXES) or Path(key).exists():
        from .loader import load_task_file

        return load_task_file(Path(key))
    if libero.is_libero_name(key) and "/" in key:
        return libero.load_libero_task(key)
    suggestions = [n for n in BUILTIN if key.split("/")[-1] in n]
    hint = f"; did you mean {', '.join(suggestions[:3])}?" if suggestions else ""
    raise TaskSpecError(
        f"unknown task {key!r}{hint} Built-in tasks: {', '.join(BUILTIN)}; "
        f"suites: {', '.join(SUITE_NAMES)}; a LIBERO task as <suite>/<task>; or give a .bddl/.yaml/.toml file"
    )


def suite_members(name: str) -> list[str] | None:
    """The task names of suite ``name``, in its order; None when ``name`` is no suite (a task, a file)."""
    if name in SUITES:
        return list(SUITES[name])
    if name in libero.SUITES:
        return libero.suite_task_names(name)
    return None


def suite_tasks(suite: str) -> list[TaskSpec]:
    members = suite_members(suite)
    if members is None:
        raise TaskSpecError(f"unknown suite {suite!r}; suites: {', '.join(SUITE_NAMES)}")
    return [get_task(name) for name in members]
