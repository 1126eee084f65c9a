"""Skill segments beside an episode: the scripted expert's phases written by every demonstration it records, and
the sidecar format itself (``schemas.skills``)."""

from __future__ import annotations

import itertools
import shutil

import pytest

from roboreel.control.experts.planner import plan_for
from roboreel.control.tasks.registry import get_task
from roboreel.learn.data.align import align_episode
from roboreel.learn.data.spec import DatasetSpec
from roboreel.replay.check import check_episode
from roboreel.replay.index import episodes_in, scan
from roboreel.schemas import skills

SEGMENTS = [skills.Segment(10, 20, 0, "reach"), skills.Segment(20, 35, 2, "grasp"), skills.Segment(35, 50, 1, "")]


def test_every_scripted_demonstration_carries_the_experts_phases(kitchen_demos):
    """One segment per step of the plan, in order, meeting end to start, spanning the steps a dataset aligns."""
    plan = [str(p) for p in plan_for(get_task("kitchen"))]
    episodes = episodes_in(kitchen_demos)
    assert len(episodes) == 3, "the sidecars are not episodes"
    for episode in episodes:
        segments = skills.read_segments(skills.sidecar_path(episode, skills.EXPERT))
        assert [s.label for s in segments] == plan
        assert [s.skill_index for s in segments] == list(range(len(plan)))
        assert all(a.end_ns == b.start_ns for a, b in itertools.pairwise(segments))
        stamps = align_episode(episode, DatasetSpec(str(kitchen_demos), obs_keys=("ee_pos",)))["stamps"]
        assert segments[0].start_ns == stamps[0] and segments[-1].end_ns >= stamps[-1]
        assert all(s.end_ns - s.start_ns >= 40 * 50_000_000 for s in segments), "each phase is 40 steps or more"


def test_the_index_lists_episodes_not_their_sidecars_and_check_knows_them(kitchen_demos, tmp_path):
    frame = scan(kitchen_demos)
    assert len(frame) == 3 and set(frame["status"]) == {"ok"}
    sidecar = skills.sidecar_path(episodes_in(kitchen_demos)[0], skills.EXPERT)
    assert check_episode(sidecar) == [], "annotations beside their episode"
    alone = tmp_path / sidecar.name
    shutil.copy(sidecar, alone)
    assert [p.what for p in check_episode(alone)] == ["not a roboreel episode (no roboreel.episode metadata)"]


def test_a_sidecar_round_trips_and_the_same_segments_give_the_same_bytes(tmp_path):
    first = skills.write_segments(skills.sidecar_path(tmp_path / "ep.mcap", "abc"), "ep", SEGMENTS)
    assert first.name == "ep.skills-abc.mcap"
    assert skills.read_segments(first) == SEGMENTS
    again = skills.write_segments(tmp_path / "again.mcap", "ep", SEGMENTS)
    assert again.read_bytes() == first.read_bytes()
    other = skills.write_segments(tmp_path / "other.mcap", "ep", [*SEGMENTS[:2], skills.Segment(35, 51, 1, "")])
    assert other.read_bytes() != first.read_bytes()


def test_bad_segments_and_bad_files_are_named(tmp_path):
    target = tmp_path / "ep.skills-x.mcap"
    with pytest.raises(skills.SidecarError, match="out of order"):
        skills.write_segments(target, "ep", SEGMENTS[::-1])
    assert not target.exists() and not list(tmp_path.iterdir()), "nothing half-written is left"
    junk = tmp_path / "junk.skills-x.mcap"
    junk.write_bytes(b"not an mcap file")
    with pytest.raises(skills.SidecarError, match=r"junk\.skills-x\.mcap.*reel discover"):
        skills.read_segments(junk)
    with pytest.raises(skills.SidecarError, match="cannot read"):
        skills.read_segments(tmp_path / "missing.mcap")
