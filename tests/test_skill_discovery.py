"""Skill discovery (BUDS): the agglomeration tree and its cut, the change-point baseline, the skill partition, the
score against the expert's phases, and ``reel discover`` on recorded kitchen demonstrations."""

from __future__ import annotations

import dataclasses
import itertools
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from roboreel.cli.main import main as reel
from roboreel.learn.data.cache import EpisodeCache
from roboreel.learn.errors import ConfigError
from roboreel.learn.skills.agglomerate import agglomerate, leaf_bounds, mid_level
from roboreel.learn.skills.changepoint import changepoint_segments
from roboreel.learn.skills.config import DiscoverConfig, DiscoveryConfig
from roboreel.learn.skills.derived import objects_near
from roboreel.learn.skills.discover import Discovery, Segmented, discover
from roboreel.learn.skills.features import Demonstration, load_demonstrations
from roboreel.learn.skills.partition import first_seen_order, merge_short, partition
from roboreel.learn.skills.score import against_expert, step_labels
from roboreel.replay.index import episodes_in
from roboreel.schemas import skills

CONFIG = Path(__file__).resolve().parents[1] / "learn" / "configs" / "buds_kitchen.yaml"


def planted(
    lengths: list[int], seed: int = 0, dims: int = 6, levels: np.ndarray | None = None
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Features holding still within each planted segment (plus a little noise) and jumping between them."""
    rng = np.random.default_rng(seed)
    levels = rng.normal(0.0, 3.0, (len(lengths), dims)) if levels is None else levels
    noisy = [level + rng.normal(0.0, 0.05, (n, dims)) for level, n in zip(levels, lengths, strict=True)]
    features = np.concatenate(noisy)
    ends = np.cumsum(lengths).tolist()
    return features, list(zip([0, *ends[:-1]], ends, strict=True))


def test_the_tree_holds_every_planted_segment_and_its_last_merges_join_them():
    features, truth = planted([60, 90, 40, 110, 70])
    tree = agglomerate(features, leaf=10)
    nodes = set(zip(tree.starts.tolist(), tree.ends.tolist(), strict=True))
    assert set(truth) <= nodes, "each planted segment is one node"
    last = tree.children[-(len(truth) - 1) :]  # the merges that join planted segments: the last ones
    joined = {(int(tree.starts[c]), int(tree.ends[c])) for pair in last for c in pair}
    assert set(truth) <= joined
    assert tree.root == 2 * tree.leaves - 2 and (tree.starts[tree.root], tree.ends[tree.root]) == (0, len(features))


def test_the_breadth_first_cut_of_a_balanced_tree_is_the_planted_segments():
    # two pairs of alike segments, the pairs far apart: the root splits the pairs, the next level each pair
    features, truth = planted([80, 80, 80, 80], seed=1, dims=1, levels=np.array([[0.0], [1.0], [10.0], [11.0]]))
    tree = agglomerate(features, leaf=10)
    assert mid_level(tree, min_length=35, segments=4) == truth
    assert mid_level(tree, min_length=80, segments=64) == truth, "segments of the minimum length are not split"
    assert mid_level(tree, min_length=1, segments=10**6)[0] == (0, 10), "the walk ends at the leaves"


def test_leaves_are_never_shorter_than_asked():
    assert leaf_bounds(95, 10).tolist() == [0, 10, 20, 30, 40, 50, 60, 70, 80, 95]
    assert leaf_bounds(7, 10).tolist() == [0, 7]


def test_change_points_find_planted_segments():
    features, truth = planted([60, 90, 40, 110], seed=2)
    assert changepoint_segments(features, 4, min_size=10) == truth
    assert changepoint_segments(features[:15], 4, min_size=10) == [(0, 15)], "too short to cut: one segment"


def test_a_fixed_number_of_skills_is_found_and_numbered_by_first_appearance():
    rng = np.random.default_rng(3)
    centres = rng.normal(0.0, 5.0, (3, 4))
    points = np.concatenate([c + rng.normal(0.0, 0.1, (8, 4)) for c in centres])[rng.permutation(24)]
    config = DiscoveryConfig(skills=3, seed=0)
    labels = partition(points, np.full(24, 50.0), config)
    assert sorted(set(labels.tolist())) == [0, 1, 2] and labels[0] == 0
    nearest = np.argmin(((points[:, None] - centres[None]) ** 2).sum(-1), axis=1)
    assert len({(a, b) for a, b in zip(labels.tolist(), nearest.tolist(), strict=True)}) == 3, "the true clusters"
    assert np.array_equal(partition(points, np.full(24, 50.0), config), labels), "seeded: the same answer"


def test_short_skills_merge_into_their_nearest_neighbour():
    points = np.array([[0.0], [0.1], [5.0], [5.1], [0.4]])
    labels = np.array([0, 0, 1, 1, 2])
    lengths = np.array([50.0, 50.0, 50.0, 50.0, 5.0])
    assert merge_short(points, labels, lengths, short=35.0).tolist() == [0, 0, 1, 1, 0]
    assert first_seen_order(np.array([7, 7, 2, 9, 2])).tolist() == [0, 0, 1, 2, 1]


def test_the_expert_scores_itself_one_and_shifted_boundaries_less(tmp_path):
    stamps = np.arange(100, dtype=np.int64) * 10
    truth = [skills.Segment(0, 300, 0), skills.Segment(300, 700, 1), skills.Segment(700, 990, 2)]
    episode = tmp_path / "ep.mcap"
    skills.write_segments(skills.sidecar_path(episode, skills.EXPERT), "ep", truth)
    demonstration = Demonstration(episode, "ep", np.zeros((100, 1)), stamps)
    assert step_labels(truth, stamps).tolist() == [0] * 30 + [1] * 40 + [2] * 30
    exact = against_expert(Discovery("x", [Segmented(demonstration, [(0, 30), (30, 70), (70, 100)], [0, 1, 2])]))
    shifted = against_expert(Discovery("x", [Segmented(demonstration, [(0, 45), (45, 85), (85, 100)], [0, 1, 2])]))
    assert exact.scores == {"ep": 1.0} and 0 < shifted.scores["ep"] < 0.8


def test_discovery_is_seeded_and_its_sidecars_are_byte_identical(kitchen_demos):
    config = DiscoverConfig.load(CONFIG, [f"data={kitchen_demos}"])
    first = discover(config)
    paths = first.write()
    assert len(paths) == len(episodes_in(kitchen_demos)) == 3
    before = [p.read_bytes() for p in paths]
    again = discover(config)
    assert again.run_id == first.run_id and [p.read_bytes() for p in again.write()] == before
    other = discover(DiscoverConfig.load(CONFIG, [f"data={kitchen_demos}", "discovery.seed=1"]))
    assert other.run_id != first.run_id, "another seed is another run, beside this one"
    for path, demonstration in zip(paths, first.demonstrations, strict=True):
        segments = skills.read_segments(path)
        assert [s.skill_index for s in segments] == demonstration.skills
        assert all(a.end_ns == b.start_ns for a, b in itertools.pairwise(segments))
        assert all(a != b for a, b in zip(demonstration.skills, demonstration.skills[1:], strict=False))


def test_reel_discover_writes_the_sidecars_and_scores_them_against_the_expert(kitchen_demos, capsys):
    assert reel(["discover", str(kitchen_demos), "--config", str(CONFIG), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert len(report["sidecars"]) == 3 and all(Path(p).exists() for p in report["sidecars"])
    assert set(report["ari"]) == set(report["demonstrations"]) and all(-1 <= v <= 1 for v in report["ari"].values())
    assert 1 <= report["skills"] <= 8
    assert reel(["discover", str(kitchen_demos), "--config", str(CONFIG), "--set", "discovery.max_skills=0"]) == 2
    assert "discovery.max_skills takes an int >= 1, got 0" in capsys.readouterr().err


def test_objects_near_weighs_the_object_the_hand_is_at_and_unknown_features_are_named():
    rel = np.array([[0.0, 0.0, 0.0, 0.3, 0.4, 0.0], [0.03, 0.04, 0.0, 0.6, 0.8, 0.0]])  # two objects, two steps
    near = objects_near(rel, 0.05)
    np.testing.assert_allclose(near, np.log([[0.05, 0.55], [0.10, 1.05]]))
    assert near[1, 0] - near[0, 0] > near[1, 1] - near[0, 1], "5 cm from the hand moves it more than 50 cm far off"
    with pytest.raises(ConfigError, match=r"unknown feature keys \['objects_far'\].*objects_near"):
        DiscoveryConfig(obs_keys=("gripper", "objects_far"))


def test_discovery_reads_derived_features_beside_observations(kitchen_demos, tmp_path):
    config = DiscoverConfig.load(CONFIG, [f"data={kitchen_demos}", f"cache={tmp_path / 'cache'}"])
    assert config.discovery.obs_keys == ("gripper", "objects_near", "articulations")
    paths = [(p, p.stem) for p in episodes_in(kitchen_demos)]
    cache = EpisodeCache(config.cache_dir)
    (demonstration,) = load_demonstrations(paths[:1], config.data, config.discovery, cache)
    arrays = cache.load(paths[0][0], dataclasses.replace(config.data, obs_keys=("objects_rel",), history=1, horizon=1))
    objects = arrays["obs/objects_rel"].shape[1] // 3
    assert demonstration.features.shape == (len(arrays["stamps"]), 2 + objects + 1), (
        "two fingers, one value an object, the stove's knob"
    )


def image_config(demos: Path, tmp_path: Path, features: str, *more: str) -> DiscoverConfig:
    settings = [f"data={demos}", f"cache={tmp_path / 'cache'}", f"discovery.features={features}",
                "discovery.image_size=32", "discovery.frame_stride=40", "discovery.fusion_steps=15", *more]  # fmt: skip
    return DiscoverConfig.load(CONFIG, settings)


def test_the_fusion_model_learns_features_from_frames_rendered_again_and_is_seeded(kitchen_demos, tmp_path):
    config = image_config(kitchen_demos, tmp_path, "fusion")
    paths = [(p, p.stem) for p in episodes_in(kitchen_demos)]
    cache = EpisodeCache(config.cache_dir)
    steps = []
    first = load_demonstrations(paths, config.data, config.discovery, cache, lambda: steps.append(1))
    assert len(steps) == 15, "one progress call per training step"
    assert [d.features.shape[1] for d in first] == [32] * 3, "the posterior mean, latent 32"
    rendered = sorted((tmp_path / "cache").glob("frames-*.npz"))
    assert len(rendered) == 3, "each demonstration's frames kept, rendered once"
    with np.load(rendered[0]) as frames:
        assert frames["agentview"].shape[1:] == (32, 32, 3) and frames["agentview"].std() > 10, "a scene, not blank"
    f = first[0].features
    assert np.array_equal(f[0], f[39]) and not np.array_equal(f[39], f[40]), "a frame every 40 steps, held"
    again = load_demonstrations(paths, config.data, config.discovery, cache)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a.features, b.features)
    found = discover(config)
    assert found.run_id != discover(image_config(kitchen_demos, tmp_path, "lowdim")).run_id
    assert all(d.segments() for d in found.demonstrations)


def test_a_pretrained_encoder_is_an_exported_program_and_a_missing_one_is_named(kitchen_demos, tmp_path):
    encoder = torch.nn.Sequential(torch.nn.Conv2d(3, 4, 8, 8), torch.nn.Flatten(), torch.nn.Linear(64, 5))
    path = tmp_path / "encoder.pt2"
    torch.export.save(torch.export.export(encoder.eval(), (torch.zeros(64, 3, 32, 32),)), str(path))
    config = image_config(kitchen_demos, tmp_path, "pretrained", f"discovery.encoder={path}")
    paths = [(p, p.stem) for p in episodes_in(kitchen_demos)][:1]
    (demonstration,) = load_demonstrations(paths, config.data, config.discovery, EpisodeCache(config.cache_dir))
    assert demonstration.features.shape[1] == 2 * 5 + 2 + 3, "5 values a camera, then the gripper and the hand"
    missing = image_config(kitchen_demos, tmp_path, "pretrained", f"discovery.encoder={tmp_path / 'none.pt2'}")
    with pytest.raises(ConfigError, match=r"none\.pt2' is no file; export it with torch\.export"):
        load_demonstrations(paths, missing.data, missing.discovery, EpisodeCache(missing.cache_dir))
    (tmp_path / "bad.pt2").write_bytes(b"not a program")
    bad = image_config(kitchen_demos, tmp_path, "pretrained", f"discovery.encoder={tmp_path / 'bad.pt2'}")
    with pytest.raises(ConfigError, match=r"bad\.pt2 is not an exported torch program"):
        load_demonstrations(paths, bad.data, bad.discovery, EpisodeCache(bad.cache_dir))
