"""The dataset index: one row per episode file of a directory, as a polars table.

The files are the truth and the index is a cache (ARCHITECTURE.md section 4): ``index.parquet``
holds, for every file, its size and modification time; a scan re-reads only the files
that are new or changed and drops those that are gone, so indexing a large dataset
again is cheap. Indexing a file reads all of it once, checking every chunk's CRC and the
summary's: a damaged file is ``corrupt`` (and stays so in the cache until it changes), so no
query over the index selects it unseen. An unreadable file or a ``.part`` left by a crash
becomes a row with a ``status`` saying so, never an exception that hides the other episodes.
Two files claiming one episode id are named by ``duplicate_ids``.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import fields
from pathlib import Path

import polars as pl

from roboreel.schemas.episode_meta import INFO_TOPIC, OUTCOME_TOPIC, EpisodeMetadata
from roboreel.schemas.errors import RoboreelError

from .episode_reader import EpisodeReader, cannot_open
from .salvage import check_file


class DatasetIndexError(RoboreelError, ValueError):
    """A directory that cannot be indexed, or a filter the index cannot answer; the message says which and why."""


INDEX_FILE = "index.parquet"
INDEX_VERSION = 2  # 2: chunk CRCs are checked (a cache of version 1 may call a corrupt file ok)
_EPISODE_TOPICS = (INFO_TOPIC, OUTCOME_TOPIC)

TOPIC_STRUCT = pl.Struct({"topic": pl.String, "type": pl.String, "count": pl.Int64})
SCHEMA = {
    "episode_id": pl.String,
    "task_id": pl.String,
    "source": pl.String,
    "outcome": pl.String,
    "robot": pl.String,
    "operator": pl.String,
    "seed": pl.Int64,
    "language_instruction": pl.String,
    "created_ns": pl.Int64,
    "duration_s": pl.Float64,
    "messages": pl.Int64,
    "topics": pl.List(TOPIC_STRUCT),
    "status": pl.String,  # ok | corrupt | incomplete | foreign | unreadable
    "error": pl.String,
    "size_bytes": pl.Int64,
    "mtime_ns": pl.Int64,
    "path": pl.String,
    "index_version": pl.Int64,
}


# Index columns copied as they are from EpisodeMetadata.
_METADATA_COLUMNS = tuple(f.name for f in fields(EpisodeMetadata) if f.name in SCHEMA)


def owner_of(path: Path) -> Path | None:
    """The episode ``path`` is a sidecar of (``<stem>.<what>.mcap`` beside ``<stem>.mcap``), or None."""
    owner = path.with_name(f"{path.name.split('.')[0]}.mcap")
    return owner if path.suffix == ".mcap" and owner != path and owner.exists() else None


def episodes_in(directory: Path) -> list[Path]:
    """The closed episodes of ``directory``, in name order: its ``.mcap`` files, less the sidecars beside an episode
    (``owner_of``), which annotate it and are not episodes of their own."""
    return [p for p in sorted(directory.glob("*.mcap")) if owner_of(p) is None]


def _episode_files(directory: Path) -> list[Path]:
    """What the index lists: the closed episodes and the ``.part`` files a recorder left."""
    return sorted([*episodes_in(directory), *directory.glob("*.mcap.part")])


def describe_file(path: Path) -> dict:
    """The index row of one file."""
    stat = path.stat()
    row: dict = dict.fromkeys(SCHEMA)
    row.update(
        path=str(path.resolve()),
        size_bytes=stat.st_size,
        mtime_ns=stat.st_mtime_ns,
        index_version=INDEX_VERSION,
        episode_id=path.name.removesuffix(".part").removesuffix(".mcap"),
        topics=[],
        messages=0,
        error="",
    )
    if stat.st_size == 0:
        row.update(status="unreadable", error="empty file (0 bytes): nothing was ever written to it; delete it")
        return row
    try:
        with open(path, "rb") as f:
            damage = check_file(f)
    except OSError as exc:
        row.update(status="unreadable", error=cannot_open(path, exc))
        return row
    try:
        with EpisodeReader(path) as reader:
            topics = reader.topics()
            meta = reader.metadata
            data_topics = [t for t in topics if t.topic not in _EPISODE_TOPICS and t.count]
            start = min((t.start_ns for t in data_topics), default=0)
            end = max((t.end_ns for t in data_topics), default=0)
            row.update(
                topics=[{"topic": t.topic, "type": t.type_name, "count": t.count} for t in topics],
                messages=sum(t.count for t in topics),
                duration_s=(end - start) / 1e9,
            )
            if damage.end.bad_chunks or not damage.summary_ok or damage.unexplained_data_crc:
                row.update(status="corrupt", error=f"{damage.describe()}; run `reel log check {path}`")
            elif not reader.indexed or not damage.end.complete:
                why = damage.end.error or "no footer: the writer never closed it"
                row.update(status="incomplete", error=f"not closed ({why}); run `reel log recover {path}`")
            else:
                row["status"] = "ok" if meta is not None else "foreign"
            if meta is not None:
                row.update({name: getattr(meta, name) for name in _METADATA_COLUMNS})
    except RoboreelError as exc:
        row.update(status="unreadable", error=str(exc).removeprefix(f"{path}: "))
    except Exception as exc:
        row.update(status="unreadable", error=f"{type(exc).__name__}: {exc}")
    return row


def duplicate_ids(frame: pl.DataFrame) -> dict[str, list[str]]:
    """Episode ids that more than one closed episode file (ok or corrupt) claims, with those files' paths."""
    closed = frame.filter(pl.col("status").is_in(["ok", "corrupt"]) & pl.col("episode_id").is_not_null())
    groups = closed.group_by("episode_id").agg(pl.col("path").sort()).filter(pl.col("path").list.len() > 1)
    return dict(sorted(zip(groups["episode_id"], groups["path"].to_list(), strict=True)))


def _load_cache(cache: Path) -> pl.DataFrame | None:
    try:
        frame = pl.read_parquet(cache)
    except Exception:
        return None
    if dict(frame.schema) != SCHEMA or (len(frame) and frame["index_version"].min() != INDEX_VERSION):
        return None
    return frame


def scan(directory: str | Path, *, use_cache: bool = True) -> pl.DataFrame:
    """Index every episode in ``directory`` (not recursive), reusing ``index.parquet`` where valid."""
    directory = Path(directory)
    if not directory.is_dir():
        what = "does not exist" if not directory.exists() else "is a file"
        raise DatasetIndexError(f"{directory} is not a directory of episodes ({what}): give the folder of DIR/*.mcap")
    cache_path = directory / INDEX_FILE
    cached = _load_cache(cache_path) if use_cache and cache_path.exists() else None
    known: dict[str, dict] = {}
    if cached is not None:
        known = {row["path"]: row for row in cached.iter_rows(named=True)}
    rows = []
    changed = cached is None
    for path in _episode_files(directory):
        stat = path.stat()
        previous = known.pop(str(path.resolve()), None)
        if previous and previous["size_bytes"] == stat.st_size and previous["mtime_ns"] == stat.st_mtime_ns:
            rows.append(previous)
        else:
            rows.append(describe_file(path))
            changed = True
    changed = changed or bool(known)  # files that disappeared
    frame = pl.DataFrame(rows, schema=SCHEMA, orient="row") if rows else pl.DataFrame(schema=SCHEMA)
    if changed and use_cache:
        _write_cache(frame, cache_path)
    return frame


def where(frame: pl.DataFrame, condition: str) -> pl.DataFrame:
    """The rows of ``frame`` for which the SQL ``condition`` holds, e.g. ``outcome = 'success'``."""
    try:
        return frame.sql(f"SELECT * FROM self WHERE {condition}")
    except pl.exceptions.PolarsError as exc:
        why = str(exc).strip().splitlines()[0].split("; valid columns")[0]
        raise DatasetIndexError(
            f"cannot filter the index with {condition!r}: {why}; write a SQL condition such as "
            f"\"outcome = 'success'\" on the columns {', '.join(frame.columns)}"
        ) from exc


def _write_cache(frame: pl.DataFrame, cache_path: Path) -> None:
    tmp = cache_path.with_name(cache_path.name + ".tmp")
    try:
        frame.write_parquet(tmp)
        os.replace(tmp, cache_path)
    except OSError:
        tmp.unlink(missing_ok=True)  # a read-only dataset is still indexable, just not cached


def topic_counts(frame: pl.DataFrame, topics: Iterable[str] | None = None) -> pl.DataFrame:
    """A wide view: one column per topic with its message count (0 where absent)."""
    exploded = frame.select("path", "topics").explode("topics").unnest("topics").drop_nulls("topic")
    if topics is not None:
        exploded = exploded.filter(pl.col("topic").is_in(list(topics)))
    wide = exploded.pivot(on="topic", index="path", values="count", aggregate_function="sum")
    return frame.select("episode_id", "path").join(wide, on="path", how="left").fill_null(0)
