"""What an episode is, as one typed record shared by the writer, the reader and the index.

It is stored twice in every episode (ARCHITECTURE.md section 4): as the ``episode/info``
message written first, so a crashed recording still says what it was, and as the
``roboreel.episode`` MCAP metadata record written on close, with the final outcome,
which other MCAP tools (Foxglove, ``mcap info``) display as is.
"""

from __future__ import annotations

import json
import secrets
import time
from dataclasses import dataclass, field, fields, replace
from importlib import metadata as importlib_metadata

from .codec import set_ns, to_ns
from .errors import RoboreelError
from .proto.roboreel.episode_pb2 import EpisodeInfo

METADATA_NAME = "roboreel.episode"
INFO_TOPIC = "episode/info"
OUTCOME_TOPIC = "episode/outcome"
SOURCES = ("teleop", "scripted", "video", "policy", "replay")
OUTCOMES = ("success", "failure", "discarded", "unknown")
_TRACKED_PACKAGES = ("roboreel", "mcap", "protobuf", "eclipse-zenoh", "mujoco", "placo", "torch", "numpy")


def package_versions() -> dict[str, str]:
    """Versions of the packages whose behaviour shapes an episode's content."""
    found = {}
    for name in _TRACKED_PACKAGES:
        try:
            found[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            continue
    return found


def new_episode_id(prefix: str = "ep") -> str:
    """Sortable by creation time, unique without coordination between recorders."""
    return f"{prefix}-{time.strftime('%Y%m%d-%H%M%S')}-{secrets.token_hex(3)}"


class EpisodeMetadataError(RoboreelError, ValueError):
    """Metadata that does not follow ARCHITECTURE.md section 4."""


@dataclass(frozen=True)
class EpisodeMetadata:
    episode_id: str
    task_id: str = ""
    language_instruction: str = ""
    robot: str = "panda"
    source: str = "scripted"
    operator: str = ""
    outcome: str = "unknown"
    seed: int = 0
    created_ns: int = field(default_factory=time.time_ns)
    parent_episode_id: str = ""
    package_versions: dict[str, str] = field(default_factory=package_versions)
    extra: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.episode_id or "/" in self.episode_id:
            raise EpisodeMetadataError(f"episode_id {self.episode_id!r} must be a non-empty file name")
        if self.source not in SOURCES:
            raise EpisodeMetadataError(f"source {self.source!r} is not one of {', '.join(SOURCES)}")
        if self.outcome not in OUTCOMES:
            raise EpisodeMetadataError(f"outcome {self.outcome!r} is not one of {', '.join(OUTCOMES)}")

    def with_outcome(self, outcome: str) -> EpisodeMetadata:
        return replace(self, outcome=outcome)

    # --- the MCAP metadata record (string to string) -------------------------------------
    def to_record(self) -> dict[str, str]:
        record = {}
        for f in fields(self):
            value = getattr(self, f.name)
            record[f.name] = json.dumps(value, sort_keys=True) if isinstance(value, dict) else str(value)
        return record

    @classmethod
    def from_record(cls, record: dict[str, str]) -> EpisodeMetadata:
        known = {f.name: f for f in fields(cls)}
        kwargs: dict = {}
        for key, value in record.items():
            if key not in known:
                continue
            if key in ("package_versions", "extra"):
                kwargs[key] = json.loads(value) if value else {}
            elif key in ("seed", "created_ns"):
                kwargs[key] = int(value)
            else:
                kwargs[key] = value
        if "episode_id" not in kwargs:
            raise EpisodeMetadataError(f"{METADATA_NAME} record has no episode_id: {sorted(record)}")
        return cls(**kwargs)

    # --- the episode/info message --------------------------------------------------------
    def to_info(self) -> EpisodeInfo:
        info = EpisodeInfo(
            episode_id=self.episode_id,
            task_id=self.task_id,
            language_instruction=self.language_instruction,
            robot=self.robot,
            source=self.source,
            operator=self.operator,
            seed=self.seed,
            parent_episode_id=self.parent_episode_id,
        )
        set_ns(info.timestamp, self.created_ns)
        info.package_versions.update(self.package_versions)
        info.extra.update(self.extra)
        return info

    @classmethod
    def from_info(cls, info: EpisodeInfo, outcome: str = "unknown") -> EpisodeMetadata:
        return cls(
            episode_id=info.episode_id,
            task_id=info.task_id,
            language_instruction=info.language_instruction,
            robot=info.robot,
            source=info.source,
            operator=info.operator,
            outcome=outcome,
            seed=info.seed,
            created_ns=to_ns(info.timestamp),
            parent_episode_id=info.parent_episode_id,
            package_versions=dict(info.package_versions),
            extra=dict(info.extra),
        )
