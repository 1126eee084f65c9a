"""What a lifelong run says as it goes (``Report``), and shows at its end: its success matrix, its metric tables.

The matrix has a row per stage's kept model and a column per task: the success of that
model on that task, from the stage that learned it on (its best checkpoint's, then what
each later stage's kept model does), blank before it is learned. Forgetting reads down a
column; a row is what the robot can do after that stage.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .metrics import Metrics, Stage, across_seeds


@dataclass(frozen=True)
class Report:
    """What a run says as it goes: a line a result, and how far the work under way is (what, done, of how many)."""

    line: Callable[[str], None] = lambda text: None
    work: Callable[[str, int, int], None] = lambda what, done, total: None


def success_matrix(stages: list[Stage]) -> tuple[list[str], np.ndarray]:
    """(tasks in learning order, (stages, tasks) success with NaN before a task is learned)."""
    tasks = [t for stage in stages for t in stage.tasks]
    matrix = np.full((len(stages), len(tasks)), np.nan)
    for s, stage in enumerate(stages):
        for j, task in enumerate(tasks):
            if task in stage.during:
                matrix[s, j] = max(stage.during[task])
            elif task in stage.after:
                matrix[s, j] = stage.after[task]
    return tasks, matrix


def heat_map(stages: list[Stage], png: Path, title: str) -> Path:
    from matplotlib.figure import Figure  # Agg, no pyplot: nothing global, no display needed

    tasks, matrix = success_matrix(stages)
    figure = Figure(figsize=(1.2 + 0.9 * len(tasks), 1.4 + 0.6 * len(stages)), layout="constrained")
    axes = figure.add_subplot()
    image = axes.imshow(np.ma.masked_invalid(matrix), vmin=0, vmax=1, cmap="viridis", aspect="auto")
    for (s, j), value in np.ndenumerate(matrix):
        if not np.isnan(value):
            axes.text(j, s, f"{value:.0%}", ha="center", va="center", color="white" if value < 0.6 else "black")
    axes.set_xticks(range(len(tasks)), [_short(t) for t in tasks], rotation=45, ha="right", fontsize=7)
    axes.set_yticks(range(len(stages)), [f"after stage {s + 1}" for s in range(len(stages))], fontsize=8)
    axes.set_title(title, fontsize=9)
    figure.colorbar(image, ax=axes, label="success")
    figure.savefig(png, dpi=100)
    return png


def _short(task: str) -> str:
    name = task.rsplit("/", 1)[-1]
    return name if len(name) <= 28 else name[:26] + "…"


def metric_rows(runs: dict[str, list[Metrics]], sizes: dict[str, list[list[int]]]) -> list[list[str]]:
    """A row per algorithm: FWT, NBT and AUC (mean ± standard error over its seeds), its seeds, and for LOTUS the
    skills after each stage (of the first seed)."""
    rows = []
    for algo, metrics in runs.items():
        summary = across_seeds(metrics)
        skills = " / ".join(str(k) for k in sizes[algo][0]) if sizes.get(algo) and sizes[algo][0] else "-"
        rows.append([algo, *("-" if summary[k] is None else str(summary[k]) for k in ("fwt", "nbt", "auc")),
                     str(len(metrics)), skills])  # fmt: skip
    return rows


COLUMNS = ["algorithm", "FWT", "NBT", "AUC", "seeds", "skills after each stage"]


def write_tables(rows: list[list[str]], stem: Path) -> tuple[Path, Path]:
    """``stem``.csv and ``stem``.md of the metric rows."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    csv = [",".join(COLUMNS)] + [",".join(f'"{v}"' if "," in v else v for v in row) for row in rows]
    stem.with_suffix(".csv").write_text("\n".join(csv) + "\n")
    md = ["| " + " | ".join(COLUMNS) + " |", "|" + " --- |" * len(COLUMNS)]
    md += ["| " + " | ".join(row) + " |" for row in rows]
    stem.with_suffix(".md").write_text("\n".join(md) + "\n")
    return stem.with_suffix(".csv"), stem.with_suffix(".md")
