"""Finding a task by name or by file: the one lookup every command uses."""

from __future__ import annotations

from pathlib import Path

from .builtin import BUILTIN, SUITES
from .spec import TaskSpec, TaskSpecError

TASK_FILE_SUFFIXES = (".bddl", ".yaml", ".yml", ".toml")


def task_names() -> list[str]:
    return list(BUILTIN)


def get_task(name_or_path: str | Path) -> TaskSpec:
    """A built-in task by name, or a task file (BDDL, YAML, TOML) by path."""
    key = str(name_or_path)
    if key in BUILTIN:
        return BUILTIN[key]()
    if key.endswith(TASK_FILE_SUFFIXES) or Path(key).exists():
        from .loader import load_task_file

        return load_task_file(Path(key))
    suggestions = [n for n in BUILTIN if key.split("/")[-1] in n]
    hint = f"; did you mean {', '.join(suggestions[:3])}?" if suggestions else ""
    raise TaskSpecError(
        f"unknown task {key!r}{hint} Built-in tasks: {', '.join(BUILTIN)}; "
        f"suites: {', '.join(SUITES)}; or give a .bddl/.yaml/.toml file"
    )


def suite_tasks(suite: str) -> list[TaskSpec]:
    if suite not in SUITES:
        raise TaskSpecError(f"unknown suite {suite!r}; suites: {', '.join(SUITES)}")
    return [BUILTIN[name]() for name in SUITES[suite]]
