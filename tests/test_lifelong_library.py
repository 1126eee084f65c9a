"""LOTUS's skill library: a planted new behaviour starts a new skill, a repeated one joins its old skill."""

from __future__ import annotations

import numpy as np

from roboreel.learn.lifelong.library import LibrarySettings, SkillLibrary

DIMS = 6


def _demo(rng: np.random.Generator, behaviours: list[int], steps: int = 40) -> tuple[np.ndarray, list]:
    """A demonstration doing ``behaviours`` one after another: behaviour i's steps point along axis i (noisy)."""
    rows, bounds = [], []
    for i, b in enumerate(behaviours):
        direction = np.zeros(DIMS)
        direction[b] = 1.0
        rows.append(direction + 0.1 * rng.standard_normal((steps, DIMS)))
        bounds.append((i * steps, (i + 1) * steps))
    return np.concatenate(rows), bounds


def _stage(rng, first: int, behaviours: list[int], demos: int):
    features, bounds = {}, {}
    for d in range(first, first + demos):
        features[f"e{d}"], bounds[f"e{d}"] = _demo(rng, behaviours)
    return features, bounds


def test_a_new_behaviour_starts_a_skill_and_a_repeated_one_joins_its_old_skill(tmp_path):
    rng = np.random.default_rng(0)
    library, settings = SkillLibrary(), LibrarySettings(seed=0)
    base_features, base_bounds = _stage(rng, 0, [0, 1, 2], demos=6)  # three behaviours
    assert library.add_stage(base_features, base_bounds, settings) == {0, 1, 2}
    assert library.size == 3, "K0 by silhouette finds the three planted behaviours"
    by_behaviour = {b: library.skills["e0"][b] for b in range(3)}
    assert all(library.skills[e] == [by_behaviour[b] for b in range(3)] for e in base_bounds)

    # stage 2: behaviour 1 again, then behaviour 4, never seen
    features, bounds = _stage(rng, 6, [1, 4], demos=3)
    touched = library.add_stage({**base_features, **features}, bounds, settings)
    assert library.size == 4 and library.sizes == [3, 4]
    assert all(library.skills[e] == [by_behaviour[1], 3] for e in bounds), "repeat -> old skill, new -> skill 3"
    assert touched == {by_behaviour[1], 3}, "only the skills that got segments are fine-tuned"
    assert library.origins[:3] == [0, 1, 2] and library.origins[3] in {0, 1, 2}, "skill 3 starts from an old one"
    assert all(library.skills[e] == [by_behaviour[b] for b in range(3)] for e in base_bounds), "old ones kept"

    path = tmp_path / "library.json"
    library.save(path)
    again = SkillLibrary.load(path)
    assert again == library


def test_a_frozen_library_puts_a_new_behaviour_in_its_nearest_old_skill():
    rng = np.random.default_rng(1)
    library, settings = SkillLibrary(), LibrarySettings(seed=0)
    base_features, base_bounds = _stage(rng, 0, [0, 1, 2], demos=6)
    library.add_stage(base_features, base_bounds, settings)
    features, bounds = _stage(rng, 6, [4], demos=2)
    library.add_stage({**base_features, **features}, bounds, settings, frozen=True)
    assert library.sizes == [3, 3] and all(library.skills[e][0] in {0, 1, 2} for e in bounds)


def test_a_new_tasks_new_behaviours_make_a_skill_each_however_their_segments_spread():
    rng = np.random.default_rng(2)
    library, settings = SkillLibrary(), LibrarySettings(seed=0)
    base_features, base_bounds = _stage(rng, 0, [0, 1, 2], demos=6)
    library.add_stage(base_features, base_bounds, settings)
    # ten demonstrations of a task doing behaviour 1 again, then two never seen (4, 5), each step far noisier
    features, bounds = {}, {}
    for d in range(6, 16):
        rows, bounds[f"e{d}"] = _demo(rng, [1, 4, 5])
        features[f"e{d}"] = rows + 0.25 * rng.standard_normal(rows.shape) * (np.arange(len(rows)) >= 40)[:, None]
    library.add_stage({**base_features, **features}, bounds, settings)
    assert library.sizes == [3, 5], "two new behaviours, two new skills: not one a segment"
    (first, second, third), *others = {tuple(library.skills[e]) for e in bounds}
    assert not others, "each behaviour's segments in one skill"
    assert first == library.skills["e0"][1] and {second, third} == {3, 4}, "the repeat joins, the new two start"
    assert len(library.origins) == 5 and set(library.origins[3:]) <= {0, 1, 2}
