"""Decoded episodes, kept as ``.npy`` arrays that training memory-maps (ARCHITECTURE.md section 7).

An entry is named by the episode file's content hash and the spec's decoding key, so an
episode that changes (re-recorded, recovered) is decoded again, and a spec that reads other
keys gets entries of its own; entries are written to a temporary directory and renamed,
so a killed run never leaves half an entry behind. DataLoader workers open the same files.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import numpy as np

from .align import align_episode
from .spec import DatasetSpec


def content_hash(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, lambda: hashlib.blake2b(digest_size=16)).hexdigest()


class EpisodeCache:
    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self.decoded = 0  # entries this cache decoded (the rest were found)

    def entry(self, episode: Path, spec: DatasetSpec) -> Path:
        return self.directory / f"{content_hash(episode)}-{spec.decoding_key()}"

    def load(self, episode: str | Path, spec: DatasetSpec) -> dict[str, np.ndarray]:
        """The episode's arrays, memory-mapped; decoded first if no entry matches its content."""
        episode = Path(episode)
        entry = self.entry(episode, spec)
        if not (entry / "done").exists():
            self._write(entry, align_episode(episode, spec), episode)
            self.decoded += 1
        return {
            f.name.removesuffix(".npy").replace("__", "/"): np.load(f, mmap_mode="r")
            for f in sorted(entry.glob("*.npy"))
        }

    def _write(self, entry: Path, arrays: dict[str, np.ndarray], episode: Path) -> None:
        tmp = entry.with_name(f".{entry.name}.{os.getpid()}")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        for key, array in arrays.items():
            np.save(tmp / f"{key.replace('/', '__')}.npy", np.ascontiguousarray(array))
        (tmp / "done").write_text(str(episode) + "\n")
        try:
            tmp.rename(entry)
        except OSError:  # another worker finished the same entry first: theirs is as good
            shutil.rmtree(tmp, ignore_errors=True)
