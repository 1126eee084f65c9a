"""Skill-discovery benchmark: our temporal agglomeration against scikit-learn's on the same features.

Run ``python benchmarks/skills.py`` (a few seconds) or ``python benchmarks/skills.py --quick``
(10 demonstrations, used by a smoke test).

What is measured, and why
-------------------------
``reel discover`` builds, for each demonstration, the tree of its segments: leaves of 10
steps, the adjacent pair nearest by the Ward-weighted L2 distance of their means merged
until one is left (``learn.skills.agglomerate``). scikit-learn's
``AgglomerativeClustering(linkage="ward")`` with a chain connectivity (each leaf linked to
its neighbours in time) builds the same tree, and is what a user would reach for. Both get
the same input, 100 demonstrations x 1,200 steps of 21 features (the kitchen's: gripper,
hand position and four objects from the hand), in 12 stretches of distinct levels plus
noise, grouped into the same leaves; the benchmark checks that the two trees are the same
merge for merge, and times each over all the demonstrations (best of ``repeats``, the two
alternating). Target: ours/scikit-learn <= 1. The mid-level cut and the skill partition
(scikit-learn's spectral clustering, the same code either way) are not timed.

The exit code is 0 whatever the results (this is a report) unless the trees differ.
"""

from __future__ import annotations

import functools
import os
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from report import pass_mark, run_in_scratch, scratch_parser, version
from rich.console import Console
from scipy.sparse import diags
from sklearn.cluster import AgglomerativeClustering

from roboreel.learn.skills.agglomerate import Tree, agglomerate, leaf_bounds

TARGET = 1.0
LEAF = 10


@dataclass(frozen=True)
class Sizes:
    demonstrations: int
    steps: int
    repeats: int


FULL = Sizes(demonstrations=100, steps=1200, repeats=5)
QUICK = Sizes(demonstrations=10, steps=1200, repeats=1)


def demonstrations(sizes: Sizes, dims: int = 21, stretches: int = 12) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    out = []
    for _ in range(sizes.demonstrations):
        levels = np.repeat(rng.normal(0.0, 3.0, (stretches, dims)), sizes.steps // stretches, axis=0)
        out.append(levels + rng.normal(0.0, 0.3, levels.shape))
    return out


def theirs(features: np.ndarray) -> np.ndarray:
    """scikit-learn's tree of the same leaves (their means), neighbours in time connected: its merges."""
    bounds = leaf_bounds(len(features), LEAF)
    leaves = np.add.reduceat(features, bounds[:-1], axis=0) / np.diff(bounds)[:, None]
    n = len(leaves)
    chain = diags([np.ones(n - 1), np.ones(n - 1)], [-1, 1], format="csr")
    clustering = AgglomerativeClustering(n_clusters=1, linkage="ward", connectivity=chain, compute_full_tree=True)
    return clustering.fit(leaves).children_


def ours(features: np.ndarray) -> Tree:
    return agglomerate(features, LEAF)


def timed(fn, data: list[np.ndarray]) -> tuple[float, list]:
    start = time.perf_counter()
    results = [fn(d) for d in data]
    return time.perf_counter() - start, results


def run(sizes: Sizes, directory: Path, console: Console) -> None:
    console.print(
        f"python {platform.python_version()}, numpy {version('numpy')}, scikit-learn {version('scikit-learn')}, "
        f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}",
        highlight=False,
    )
    data = demonstrations(sizes)
    best = {"ours": float("inf"), "theirs": float("inf")}
    trees, merges = [], []
    for rep in range(sizes.repeats):
        for who in ("ours", "theirs") if rep % 2 == 0 else ("theirs", "ours"):
            seconds, results = timed(ours if who == "ours" else theirs, data)
            best[who] = min(best[who], seconds)
            (trees if who == "ours" else merges)[:] = results
    pairs = zip(trees, merges, strict=True)
    same = sum(np.array_equal(np.sort(t.children, axis=1), np.sort(m, axis=1)) for t, m in pairs)
    ratio = best["ours"] / best["theirs"]
    console.print(
        f"{sizes.demonstrations} demonstrations x {sizes.steps} steps, leaves of {LEAF}: ours {best['ours']:.3f} s, "
        f"scikit-learn {best['theirs']:.3f} s (best of {sizes.repeats}); the same tree in {same} of "
        f"{sizes.demonstrations}",
        highlight=False,
    )
    console.print("\n[bold]Targets[/bold]")
    console.print(f"agglomeration ours/scikit-learn {ratio:.2f} <= {TARGET:g}: {pass_mark(ratio <= TARGET)}",
                  highlight=False)  # fmt: skip
    console.print(f"the same trees as scikit-learn's: {pass_mark(same == sizes.demonstrations)}", highlight=False)
    if same != sizes.demonstrations:
        raise SystemExit("error: the trees differ from scikit-learn's")


def main(argv: list[str] | None = None) -> int:
    parser = scratch_parser(__doc__, "10 demonstrations, one run each (< 10 s)")
    args = parser.parse_args(argv)
    sizes = QUICK if args.quick else FULL
    return run_in_scratch(functools.partial(run, sizes), "roboreel-skills-", args.dir, args.keep)


if __name__ == "__main__":
    sys.exit(main())
