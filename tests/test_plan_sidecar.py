"""An imitation plan round-trips through its sidecar: every node, edge and array as written, byte for byte."""

from __future__ import annotations

import numpy as np
import pytest

from roboreel.replay.index import episodes_in
from roboreel.schemas import codec, plan
from roboreel.schemas.messages import ObjectGraph


def _graph(rng: np.random.Generator, keyframe: int) -> ObjectGraph:
    graph = ObjectGraph(video_id="video-1", keyframe=keyframe, frame=12 * keyframe)
    codec.set_ns(graph.timestamp, 1_000_000_000 + keyframe * 600_000_000)
    for name in ("mug", "coaster"):
        node = graph.objects.add(name=name)
        node.points.CopyFrom(codec.tensor(rng.normal(0, 0.05, (200, 3)).astype(np.float32)))
        node.colors.CopyFrom(codec.tensor(rng.integers(0, 255, (200, 3), dtype=np.uint8)))
    graph.hand.closed = keyframe == 1
    graph.hand.contacts.CopyFrom(codec.tensor(rng.normal(0, 0.01, (5 * (keyframe == 1), 3)).astype(np.float32)))
    for _ in range(3):
        point = graph.points.add(object="mug")
        point.trajectory.CopyFrom(codec.tensor(rng.normal(0, 0.1, (12, 3)).astype(np.float32)))
    graph.contacts.add(a="mug", b="hand" if keyframe == 1 else "coaster")
    return graph


def test_a_plan_round_trips_through_its_sidecar(tmp_path):
    video = tmp_path / "video-1.mcap"
    video.write_bytes(b"")  # the episode the plan sits beside
    rng = np.random.default_rng(0)
    graphs = [_graph(rng, k) for k in range(3)]
    path = plan.write_plan(plan.plan_path(video), graphs)
    assert path == tmp_path / "video-1.plan.mcap"
    back = plan.read_plan(path)
    assert back == graphs, "every field as written"
    np.testing.assert_array_equal(codec.array(back[1].objects[0].points), codec.array(graphs[1].objects[0].points))
    assert codec.array(back[1].hand.contacts).shape == (5, 3) and back[1].hand.closed
    assert [codec.to_ns(g.timestamp) for g in back] == [1_000_000_000, 1_600_000_000, 2_200_000_000]
    (tmp_path / "again").mkdir()
    assert plan.write_plan(tmp_path / "again" / "v.plan.mcap", graphs).read_bytes() == path.read_bytes(), "same bytes"
    assert episodes_in(tmp_path) == [video], "a sidecar, not an episode"


def test_a_plan_out_of_order_or_damaged_is_refused_by_name(tmp_path):
    rng = np.random.default_rng(1)
    with pytest.raises(plan.SidecarError, match="keyframes are \\[1, 0\\]"):
        plan.write_plan(tmp_path / "x.plan.mcap", [_graph(rng, 1), _graph(rng, 0)])
    junk = tmp_path / "y.plan.mcap"
    junk.write_bytes(b"\x89MCAP0\r\n garbage")
    with pytest.raises(plan.SidecarError, match=r"y\.plan\.mcap: not a ObjectGraph sidecar.*reel imitate"):
        plan.read_plan(junk)
