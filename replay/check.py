"""Structural and semantic checks of one episode file (``reel log check``).

Structure: MCAP magic, a summary section, every chunk's CRC (each damaged chunk is one
problem, with its byte range and what it held), the summary's CRC, every message decodable
with its own schema. Ours: the ``roboreel.episode`` record is present and valid, agrees
with ``episode/info`` and the file name, and every topic carries the type the topic
registry gives it. Each problem says where it is and how to fix it.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

from roboreel.schemas.episode_meta import INFO_TOPIC, METADATA_NAME, EpisodeMetadata, EpisodeMetadataError
from roboreel.schemas.registry import REGISTRY, TopicRegistry

from .episode_reader import EpisodeReader, EpisodeReadError
from .index import owner_of
from .salvage import FileDamage, check_file


@dataclass(frozen=True)
class Problem:
    severity: str  # "error" | "warning"
    where: str
    what: str
    fix: str = ""

    def as_dict(self) -> dict[str, str]:
        return asdict(self)


def check_episode(path: str | Path, *, registry: TopicRegistry = REGISTRY) -> list[Problem]:
    """Every problem found in ``path``; an empty list means the episode is sound.

    A damaged chunk is one problem, named by its byte offset: the stages that read messages
    would only fail again on it, so their errors are not repeated as problems of their own.
    """
    path = Path(path)
    try:
        reader = EpisodeReader(path)
    except (EpisodeReadError, OSError) as exc:
        return [_unopenable(path, exc)]
    with open(path, "rb") as f:
        damage = check_file(f)
    stages = (
        ("metadata", lambda: _check_metadata(path, reader)),
        ("topics", lambda: _check_topics(reader, registry)),
    )
    if not damage.end.bad_chunks:  # every message of a damaged file is read again after recovery
        stages = (("messages", lambda: _check_messages(reader)), *stages)
    problems = _check_structure(path, reader, damage)
    with reader:
        for stage, run in stages:
            try:
                problems += run()
            except Exception as exc:  # a damaged file must produce findings, not a traceback
                if damage.damaged:
                    continue  # the damage found above is the cause, and its fix is given there
                problems.append(
                    Problem(
                        "error",
                        f"{path} ({stage})",
                        f"unreadable: {type(exc).__name__}: {exc}",
                        f"reel log recover {path} -o FIXED.mcap keeps the readable chunks",
                    )
                )
    return problems


def _unopenable(path: Path, exc: OSError) -> Problem:
    cause = exc.__cause__ if isinstance(exc.__cause__, OSError) else exc
    if isinstance(cause, PermissionError):
        return Problem("error", str(path), "permission denied: you may not read this file", f"chmod a+r {path}")
    if isinstance(cause, FileNotFoundError):
        return Problem("error", str(path), "no such file", "check the path")
    return Problem("error", str(path), str(exc), "the file is not an MCAP episode")


def _check_structure(path: Path, reader: EpisodeReader, damage: FileDamage) -> list[Problem]:
    keep = f"reel log recover {path} -o FIXED.mcap keeps every intact chunk"
    problems = [
        Problem(
            "error",
            f"bytes {bad.offset}..{bad.offset + bad.length}",
            f"corrupt chunk, skipped when reading: {bad.why}"
            + (f"; it held {bad.messages} messages" if bad.messages is not None else ""),
            keep,
        )
        for bad in damage.end.bad_chunks
    ]
    end = damage.end
    if end.cut:
        problems.append(
            Problem(
                "error",
                f"byte {end.good_bytes}",
                f"truncated: {end.error}; the last {end.lost_bytes} bytes are an unfinished record",
                f"reel log recover {path} keeps every whole chunk before the cut",
            )
        )
    elif not end.complete:
        what = end.error or "no footer: the writer never closed this file (it stopped between two records)"
        problems.append(Problem("error", f"byte {end.good_bytes}", what, f"reel log recover {path}"))
    elif not reader.indexed:
        problems.append(
            Problem(
                "error", str(path), "no summary section: the writer never closed this file", f"reel log recover {path}"
            )
        )
    if damage.unexplained_data_crc:
        problems.append(
            Problem(
                "error",
                "data section",
                "CRC mismatch outside every chunk (a message index or a record between chunks); every chunk is intact",
                f"reel log recover {path} -o FIXED.mcap rewrites what lies between the chunks",
            )
        )
    if not damage.summary_ok:
        problems.append(
            Problem(
                "error",
                "summary section",
                "CRC mismatch: the index of the file is damaged",
                f"reel log recover {path} -o FIXED.mcap rebuilds it from the data",
            )
        )
    return problems


def _check_messages(reader: EpisodeReader) -> list[Problem]:
    failures: Counter[str] = Counter()
    first: dict[str, str] = {}
    decodable = [t.topic for t in reader.topics() if t.decodable]
    for raw in reader.iter_raw(decodable):
        try:
            reader.decode(raw)
        except Exception as exc:
            failures[raw.topic] += 1
            first.setdefault(raw.topic, f"log_time {raw.log_time}: {exc}")
    problems = [
        Problem(
            "error",
            topic,
            f"{n} messages do not decode as {reader.type_name(topic)} (first at {first[topic]})",
            "the writer and the schema disagree; re-record or rewrite this topic",
        )
        for topic, n in failures.items()
    ]
    problems += [Problem("warning", topic, f"not decodable: {why}") for topic, why in reader.undecodable.items()]
    return problems


def _check_metadata(path: Path, reader: EpisodeReader) -> list[Problem]:
    record = reader.metadata_records().get(METADATA_NAME)
    has_info = INFO_TOPIC in {t.topic for t in reader.topics()}
    if record is None and not has_info:
        if owner_of(path) is not None:  # a sidecar: annotations beside their episode
            return []
        return [
            Problem(
                "warning",
                str(path),
                "not a roboreel episode (no roboreel.episode metadata)",
                "foreign MCAP files can be read and viewed, but not indexed as episodes",
            )
        ]
    problems = []
    if record is None:
        problems.append(
            Problem(
                "error", METADATA_NAME, "metadata record missing (episode was not closed)", f"reel log recover {path}"
            )
        )
        return problems
    try:
        meta = EpisodeMetadata.from_record(record)
    except (EpisodeMetadataError, ValueError) as exc:
        return [Problem("error", METADATA_NAME, f"invalid metadata: {exc}", "rewrite the episode with valid metadata")]
    stem = path.name.removesuffix(".part").removesuffix(".mcap")
    if meta.episode_id != stem:
        problems.append(
            Problem(
                "warning",
                METADATA_NAME,
                f"episode_id {meta.episode_id!r} differs from file name {stem!r}",
                f"rename the file to {meta.episode_id}.mcap",
            )
        )
    info = next(reader.messages([INFO_TOPIC]), None) if has_info else None
    if info is not None:
        info = info.message
        if info.episode_id != meta.episode_id:
            problems.append(
                Problem(
                    "error",
                    INFO_TOPIC,
                    f"episode/info says {info.episode_id!r}, metadata says {meta.episode_id!r}",
                    "the file mixes two episodes",
                )
            )
    else:  # never written, or lost with a damaged chunk
        problems.append(Problem("warning", INFO_TOPIC, "missing: a crash would leave no description of this episode"))
    return problems


def _check_topics(reader: EpisodeReader, registry: TopicRegistry) -> list[Problem]:
    problems = []
    for info in reader.topics():
        pattern = registry.lookup(info.topic)
        if pattern is None:
            problems.append(
                Problem(
                    "warning",
                    info.topic,
                    f"topic not in the registry ({info.type_name})",
                    "register it with TopicRegistry.register if roboreel should know it",
                )
            )
        elif pattern.type_name != info.type_name:
            problems.append(
                Problem(
                    "error",
                    info.topic,
                    f"carries {info.type_name}, the registry says {pattern.type_name}",
                    "fix the producer of this topic",
                )
            )
    return problems
