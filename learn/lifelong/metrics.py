"""LIBERO's lifelong-learning metrics (FWT, NBT, AUC) from a run's success matrix, the base stage as stage 1.

A results file (``results.json``, what ``reel lifelong`` writes and ``reel lifelong metrics``
reads) holds, per stage, the tasks it learns, their success at each checkpoint evaluated
during the stage (``during``) and the success of the stage's kept model on every task of the
earlier stages (``after``)::

    {"stages": [
      {"tasks": ["a", "b"], "during": {"a": [0.1, 0.5, 0.4], "b": [0.0, 0.3, 0.6]}, "after": {}},
      {"tasks": ["c"], "during": {"c": [0.2, 0.4]}, "after": {"a": 0.3, "b": 0.5}}
    ]}

The stage's kept model is its best checkpoint, so a task's ``during`` values after its peak
count as the peak (LIBERO clamps them). For task j learned in stage s(j) of S, with
c_{s(j),j} = max(during_j) and c_{τ,j} the success of stage τ's kept model on j:

- FWT_j = mean(clamped during_j): how fast and how well it is learned;
- NBT_j = mean over τ > s(j) of (c_{s(j),j} - c_{τ,j}): what later stages made it forget (lower is
  better); defined only when s(j) < S;
- AUC_j = (FWT_j + Σ_{τ > s(j)} c_{τ,j}) / (S - s(j) + 1).

FWT and AUC are means over every task, NBT over the tasks it is defined for; across seeds,
mean and standard error. ``rollout_noise`` says how much of a run's figures its rollouts alone
could move: what a difference between two runs must exceed to be more than the dice.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ResultsError


@dataclass(frozen=True)
class Stage:
    tasks: tuple[str, ...]
    during: dict[str, tuple[float, ...]]  # per task it learns: success at each checkpoint of this stage
    after: dict[str, float]  # per task of an earlier stage: the success of this stage's kept model


@dataclass(frozen=True)
class TaskMetrics:
    fwt: float
    nbt: float | None  # None for the last stage's tasks: nothing came after them
    auc: float


@dataclass(frozen=True)
class Metrics:
    fwt: float
    nbt: float | None  # None when only one stage ran
    auc: float
    tasks: dict[str, TaskMetrics]

    def to_dict(self) -> dict[str, Any]:
        tasks = {name: {"fwt": t.fwt, "nbt": t.nbt, "auc": t.auc} for name, t in self.tasks.items()}
        return {"fwt": self.fwt, "nbt": self.nbt, "auc": self.auc, "tasks": tasks}


def clamped(during: tuple[float, ...]) -> list[float]:
    """``during`` with every value after its (first) peak replaced by the peak: the best checkpoint is kept."""
    peak = max(range(len(during)), key=during.__getitem__)
    return [*during[: peak + 1], *[during[peak]] * (len(during) - peak - 1)]


def metrics(stages: list[Stage]) -> Metrics:
    """FWT, NBT and AUC of every task and over the run (the module's docstring has the definitions)."""
    total = len(stages)
    tasks: dict[str, TaskMetrics] = {}
    for s, stage in enumerate(stages, start=1):
        for task in stage.tasks:
            curve = stage.during[task]
            fwt = sum(clamped(curve)) / len(curve)
            later = [stages[t - 1].after[task] for t in range(s + 1, total + 1)]
            nbt = sum(max(curve) - c for c in later) / len(later) if later else None
            tasks[task] = TaskMetrics(fwt, nbt, (fwt + sum(later)) / (total - s + 1))
    defined = [t.nbt for t in tasks.values() if t.nbt is not None]
    return Metrics(
        fwt=_mean([t.fwt for t in tasks.values()]),
        nbt=_mean(defined) if defined else None,
        auc=_mean([t.auc for t in tasks.values()]),
        tasks=tasks,
    )


def rollout_noise(stages: list[Stage], rollouts: int, draws: int = 2000, seed: int = 0) -> dict[str, float | None]:
    """The standard deviation of FWT, NBT and AUC over ``draws`` success matrices with every rate drawn again as
    Binomial(``rollouts``, rate) / ``rollouts`` (a parametric bootstrap): the spread the rollouts alone give a run's
    figures, training held fixed. A rate of 0 or 1 is drawn as itself, so it is a lower bound of that spread."""
    rng = np.random.default_rng(seed)

    def drawn(rates: tuple[float, ...]) -> tuple[float, ...]:
        return tuple(rng.binomial(rollouts, np.asarray(rates)) / rollouts)

    runs = []
    for _ in range(draws):
        again = [Stage(st.tasks, {t: drawn(c) for t, c in st.during.items()},
                       dict(zip(st.after, drawn(tuple(st.after.values())), strict=True))) for st in stages]  # fmt: skip
        runs.append(metrics(again))
    nbts = [m.nbt for m in runs if m.nbt is not None]
    return {"fwt": float(np.std([m.fwt for m in runs])), "nbt": float(np.std(nbts)) if nbts else None,
            "auc": float(np.std([m.auc for m in runs]))}  # fmt: skip


@dataclass(frozen=True)
class Summary:
    """One metric across seeds: the mean and its standard error (0 for one seed)."""

    mean: float
    stderr: float
    values: tuple[float, ...]

    @classmethod
    def of(cls, values: list[float]) -> Summary:
        mean = _mean(values)
        if len(values) < 2:
            return cls(mean, 0.0, tuple(values))
        var = sum((v - mean) ** 2 for v in values) / (len(values) - 1)
        return cls(mean, math.sqrt(var / len(values)), tuple(values))

    def __str__(self) -> str:
        return f"{self.mean:.2f} ± {self.stderr:.2f}"


def across_seeds(runs: list[Metrics]) -> dict[str, Summary | None]:
    """Each metric's mean ± standard error over runs (seeds); NBT over the runs that define it."""
    nbts = [m.nbt for m in runs if m.nbt is not None]
    return {
        "fwt": Summary.of([m.fwt for m in runs]),
        "nbt": Summary.of(nbts) if nbts else None,
        "auc": Summary.of([m.auc for m in runs]),
    }


def load_results(path: str | Path) -> list[Stage]:
    """The stages of a results file, checked: every problem names the file, the stage (from 1) and the task."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise ResultsError(f"{path}: cannot be read ({exc.strerror or exc})") from exc
    except json.JSONDecodeError as exc:
        raise ResultsError(f"{path}: not JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") from exc
    return parse_results(data, str(path))


def parse_results(data: Any, where: str = "results") -> list[Stage]:
    if not isinstance(data, dict) or not isinstance(data.get("stages"), list) or not data["stages"]:
        raise ResultsError(f'{where}: expected {{"stages": [...]}} with at least one stage')
    stages: list[Stage] = []
    learned: list[str] = []
    for s, raw in enumerate(data["stages"], start=1):
        at = f"{where}: stage {s}"
        if not isinstance(raw, dict):
            raise ResultsError(f'{at}: expected an object with "tasks", "during" and "after", got {raw!r}')
        tasks = raw.get("tasks")
        if not isinstance(tasks, list) or not tasks or not all(isinstance(t, str) for t in tasks):
            raise ResultsError(f'{at}: "tasks" must be a non-empty list of task names, got {tasks!r}')
        again = [t for t in tasks if t in learned or tasks.count(t) > 1]
        if again:
            raise ResultsError(f"{at}: task {again[0]!r} is learned more than once; each task belongs to one stage")
        during = _table(raw, "during", at, tasks)
        curves = {}
        for task, values in during.items():
            if not isinstance(values, list) or not values:
                raise ResultsError(f'{at}, task {task!r}: "during" must be a non-empty list of success rates, '
                                   f"got {values!r}")  # fmt: skip
            curves[task] = tuple(_rate(v, f"{at}, task {task!r}, during[{i}]") for i, v in enumerate(values))
        after = {task: _rate(v, f"{at}, task {task!r}, after") for task, v in _table(raw, "after", at, learned).items()}
        stages.append(Stage(tuple(tasks), curves, after))
        learned += tasks
    return stages


def _table(raw: dict, key: str, at: str, expected: list[str]) -> dict:
    """``raw[key]``, a mapping holding exactly the ``expected`` tasks."""
    table = raw.get(key, {} if key == "after" and not expected else None)
    if not isinstance(table, dict):
        raise ResultsError(f'{at}: "{key}" must map task names to success, got {table!r}')
    missing = [t for t in expected if t not in table]
    if missing:
        what = "this stage's task" if key == "during" else "a task of an earlier stage"
        raise ResultsError(f'{at}, task {missing[0]!r}: missing from "{key}" ({what})')
    extra = [t for t in table if t not in expected]
    if extra:
        what = "learned in this stage" if key == "during" else "learned in an earlier stage"
        raise ResultsError(f'{at}, task {extra[0]!r}: in "{key}" but not {what}')
    return table


def _rate(value: Any, at: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= 1:
        raise ResultsError(f"{at}: a success rate is a number in [0, 1], got {value!r}")
    return float(value)


def _mean(values: list[float]) -> float:
    return sum(values) / len(values)
