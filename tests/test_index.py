"""The dataset index: one row per episode, cached in index.parquet, refreshed only where files changed."""

from __future__ import annotations

import json
import os

import polars as pl

from roboreel.cli.main import main as reel
from roboreel.recorder.synthetic import SyntheticSpec, write_synthetic_episode
from roboreel.replay import index
from tests.conftest import T0


def test_index_has_one_row_per_episode(synthetic_dir):
    frame = index.scan(synthetic_dir)
    assert frame.height == 3
    assert set(frame.columns) >= {
        "episode_id",
        "task_id",
        "source",
        "outcome",
        "duration_s",
        "topics",
        "size_bytes",
        "path",
    }
    row = frame.filter(pl.col("episode_id") == "ep-1").row(0, named=True)
    assert (row["task_id"], row["source"], row["outcome"], row["status"]) == (
        "synthetic_lift",
        "scripted",
        "success",
        "ok",
    )
    assert abs(row["duration_s"] - 0.99) < 0.02
    counts = {t["topic"]: t["count"] for t in row["topics"]}
    assert counts["panda/joint_states"] == 100 and counts["panda/action"] == 20
    assert row["size_bytes"] == (synthetic_dir / "ep-1.mcap").stat().st_size
    wide = index.topic_counts(frame, ["panda/joint_states"])
    assert wide["panda/joint_states"].to_list() == [100, 100, 100]
    assert (synthetic_dir / index.INDEX_FILE).exists()


def test_cache_is_reused_and_refreshed_per_file(synthetic_dir, monkeypatch):
    index.scan(synthetic_dir)
    described = []
    real = index.describe_file
    monkeypatch.setattr(index, "describe_file", lambda p: described.append(p.name) or real(p))
    index.scan(synthetic_dir)
    assert described == [], "unchanged files are not re-read"

    write_synthetic_episode(synthetic_dir, "ep-new", SyntheticSpec(duration_s=0.5, image_size=0), start_ns=T0)
    os.remove(synthetic_dir / "ep-0.mcap")
    frame = index.scan(synthetic_dir)
    assert described == ["ep-new.mcap"]
    assert sorted(frame["episode_id"]) == ["ep-1", "ep-2", "ep-new"]
    cached = pl.read_parquet(synthetic_dir / index.INDEX_FILE)
    assert sorted(cached["episode_id"]) == ["ep-1", "ep-2", "ep-new"]


def test_broken_cache_is_rebuilt(synthetic_dir):
    (synthetic_dir / index.INDEX_FILE).write_bytes(b"garbage")
    assert index.scan(synthetic_dir).height == 3


def test_incomplete_and_unreadable_files_get_rows_not_exceptions(synthetic_dir):
    data = (synthetic_dir / "ep-0.mcap").read_bytes()
    (synthetic_dir / "crashed.mcap.part").write_bytes(data[: len(data) // 2])
    (synthetic_dir / "junk.mcap").write_bytes(b"junk")
    frame = index.scan(synthetic_dir)
    status = dict(
        zip(frame["path"].map_elements(os.path.basename, return_dtype=pl.String), frame["status"], strict=True)
    )
    assert status["crashed.mcap.part"] == "incomplete" and status["junk.mcap"] == "unreadable"
    assert status["ep-1.mcap"] == "ok"


def test_reel_ls_table_and_json(synthetic_dir, capsys):
    assert reel(["ls", str(synthetic_dir)]) == 0
    out = capsys.readouterr().out
    assert "ep-0" in out and "success: 3" in out
    assert reel(["ls", str(synthetic_dir), "--json", "--where", "episode_id <> 'ep-0'"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert sorted(r["episode_id"] for r in rows) == ["ep-1", "ep-2"]
    assert reel(["ls", str(synthetic_dir / "nope")]) == 2
    assert "not a directory" in capsys.readouterr().err
