"""Training samples from cached episodes: windows of observations and the actions that follow them.

A sample at control step ``t`` holds the observations of steps ``t - history + 1 .. t``, the
actions that answered each of them (``window_action``, what a recurrent policy is trained on
step by step) and the actions of steps ``t .. t + horizon - 1`` (``action``); windows reaching
past an episode's ends repeat its first or last step (robomimic's padding). With a text encoder,
each sample also carries its episode's instruction as a vector (``language``, ``learn.data.language``).
Episodes are split into
train and validation whole, so no episode is in both. Low-dimensional observations and
actions are standardised by statistics of the training episodes, kept with the checkpoint.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl
import torch
from torch.utils.data import Dataset

from roboreel.replay.index import duplicate_ids, scan

from .align import SCENE, DatasetError
from .cache import EpisodeCache
from .language import TextEncoder
from .skills import skill_labels
from .spec import DatasetSpec

log = logging.getLogger(__name__)

#: Standard deviations below this are treated as this (a constant dimension is not blown up).
STD_FLOOR = 1e-6


@dataclass
class KeyStats:
    mean: np.ndarray
    std: np.ndarray
    min: np.ndarray
    max: np.ndarray


class Stats(dict[str, KeyStats]):
    """Per key (``obs/<key>``, ``action``): mean, std, min, max over the training episodes."""

    @classmethod
    def of(cls, episodes: list[dict[str, np.ndarray]]) -> Stats:
        stats = cls()
        for key in (k for k in episodes[0] if k == "action" or k.startswith("obs/")):
            rows = np.concatenate([np.asarray(e[key], dtype=np.float64) for e in episodes])
            stats[key] = KeyStats(rows.mean(0), np.maximum(rows.std(0), STD_FLOOR), rows.min(0), rows.max(0))
        return stats

    def widened(self, data: Stats) -> Stats:
        """These statistics, with each value that never moved in the data they came from (its std at the floor)
        given the spread it has in ``data``. A model starting from these statistics reads its old inputs exactly as
        before (such a value is at its mean, 0 normalised, either way), and a value that a new task moves (the
        stove's knob, which no earlier task turned) is not blown up by the floor into the hundred thousands."""
        out = Stats()
        for key, known in self.items():
            std = known.std.copy()
            if key != "action" and key in data:
                still = (std <= STD_FLOOR) & (data[key].std > STD_FLOOR)
                std[still] = data[key].std[still]
            out[key] = KeyStats(known.mean, std, known.min, known.max)
        return out

    def to_json(self) -> str:
        return json.dumps(
            {k: {f: getattr(s, f).tolist() for f in ("mean", "std", "min", "max")} for k, s in self.items()}
        )

    @classmethod
    def from_json(cls, text: str) -> Stats:
        return cls(
            {
                k: KeyStats(*(np.asarray(v[f]) for f in ("mean", "std", "min", "max")))
                for k, v in json.loads(text).items()
            }
        )

    def normalize(self, key: str, values: np.ndarray) -> np.ndarray:
        """Observations to zero mean and unit deviation; actions to [-1, 1] by their range (robomimic's), which a
        policy's tanh-squashed output covers."""
        s = self[key]
        if key == "action":
            half = np.maximum((s.max - s.min) / 2, STD_FLOOR)
            return ((values - (s.max + s.min) / 2) / half).astype(np.float32)
        return ((values - s.mean) / s.std).astype(np.float32)

    def denormalize(self, key: str, values: np.ndarray) -> np.ndarray:
        s = self[key]
        if key == "action":
            return values * np.maximum((s.max - s.min) / 2, STD_FLOOR) + (s.max + s.min) / 2
        return values * s.std + s.mean


class EpisodeDataset(Dataset):
    """Samples by index, fetched a batch at a time (``__getitems__``, which DataLoader calls with a batch's indices).

    Low-dimensional rows and actions of every episode are normalised once and held in one
    array per key (a few MB even for thousands of demonstrations), so a batch is one fancy
    index per key. Image frames stay in the cache files and are read with ``pread`` into the
    batch, never through the cache's memory maps: resident memory does not grow with the data
    set, and DataLoader workers share nothing but the file names.
    """

    def __init__(
        self,
        episodes: list[dict[str, np.ndarray]],
        spec: DatasetSpec,
        stats: Stats,
        language: np.ndarray | None = None,  # (episodes, dim): each episode's instruction, encoded
        tasks: tuple[str, ...] = (),  # each episode's task id (what a run rolls out on, learn.selection)
        skills: int = 0,  # the skills the episodes' steps are labelled with (``skill``, ``subgoal_step``), if any
        instructions: tuple[str, ...] = (),  # with skills: every instruction of the data, sorted
        episode_instructions: tuple[str, ...] = (),  # with skills: each episode's (``instruction``: its index)
    ) -> None:
        self.episodes, self.spec, self.stats, self.language = episodes, spec, stats, language
        self.tasks = tasks
        lengths = np.array([len(e["action"]) for e in episodes], dtype=np.int64)
        self.starts = np.cumsum(lengths) - lengths
        self.episode_of = np.repeat(np.arange(len(episodes)), lengths)  # sample -> its episode
        self.step_of = np.arange(int(lengths.sum())) - np.repeat(self.starts, lengths)  # sample -> its step
        self.lengths = lengths
        self.rows: dict[str, np.ndarray] = {}
        if episodes:
            keys = [k for k in episodes[0] if k == "action" or k.startswith("obs/")]
            self.rows = {k: stats.normalize(k, np.concatenate([np.asarray(e[k]) for e in episodes])) for k in keys}
        cameras = [k for k in (episodes[0] if episodes else ()) if k.startswith("image/")]
        self.frames = {k: [FrameFile.of(e[k]) for e in episodes] for k in cameras}
        self.skills, self.instructions = skills, instructions
        if skills and episodes:  # each sample's skill, and the row of its subgoal's state
            self.skill = np.concatenate([e["skill"] for e in episodes])
            rows = [start + e["subgoal_step"] for start, e in zip(self.starts, episodes, strict=True)]
            self.subgoal_row = np.concatenate(rows)
            self.instruction_of = np.array([instructions.index(t) for t in episode_instructions], dtype=np.int64)

    def __len__(self) -> int:
        return len(self.episode_of)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return {k: v[0] for k, v in self.__getitems__([i]).items()}

    def __getitems__(self, indices: list[int]) -> dict[str, torch.Tensor]:
        index = np.asarray(indices, dtype=np.int64)
        episode, step = self.episode_of[index], self.step_of[index]
        n, start = self.lengths[episode][:, None], self.starts[episode][:, None]
        past = np.clip(step[:, None] + np.arange(1 - self.spec.history, 1), 0, n - 1)
        future = np.clip(step[:, None] + np.arange(self.spec.horizon), 0, n - 1)
        batch = {
            "action": torch.from_numpy(self.rows["action"][start + future]),
            "window_action": torch.from_numpy(self.rows["action"][start + past]),  # answering each observation
        }
        for key, rows in self.rows.items():
            if key != "action":
                batch[key] = torch.from_numpy(rows[start + past])
        for key, files in self.frames.items():  # (batch, history, 3, H, W) uint8; augmented and scaled on batches
            frames = np.stack([files[e].read(steps) for e, steps in zip(episode, past, strict=True)])
            batch[key] = torch.from_numpy(np.ascontiguousarray(frames.transpose(0, 1, 4, 2, 3)))
        if self.language is not None:
            batch["language"] = torch.from_numpy(self.language[episode])
        if self.skills:  # the skill of the window's last step, and its subgoal: that state's observations, side by side
            batch["skill"] = torch.from_numpy(self.skill[index])
            batch["instruction"] = torch.from_numpy(self.instruction_of[episode])
            goal = self.subgoal_row[index]
            batch["subgoal"] = torch.from_numpy(np.concatenate([self.rows[k][goal] for k in self.subgoal_keys], -1))
        return batch

    @property
    def subgoal_keys(self) -> list[str]:
        """The observations a subgoal is made of, in the order they are side by side: every low-dim key."""
        return [k for k in self.rows if k.startswith("obs/")]


def batched(batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """DataLoader's ``collate_fn`` for a dataset that fetches whole batches: the batch as it is."""
    return batch


@dataclass
class FrameFile:
    """One episode's frames in a cache ``.npy`` file, read row by row with ``pread`` (no mapping, no copy kept)."""

    path: str
    offset: int  # bytes before the first frame
    shape: tuple[int, ...]  # of one frame
    dtype: np.dtype
    _fd: tuple[int, int] | None = None  # (pid, descriptor): a DataLoader worker opens its own

    @classmethod
    def of(cls, array: np.ndarray) -> FrameFile:
        if not isinstance(array, np.memmap) or array.filename is None:
            raise TypeError("frames are read from the cache's memory-mapped .npy files")
        return cls(str(array.filename), int(array.offset), tuple(array.shape[1:]), array.dtype)

    def read(self, steps: np.ndarray) -> np.ndarray:
        """Frames at ``steps`` (consecutive runs are read in one call each)."""
        size = int(np.prod(self.shape)) * self.dtype.itemsize
        out = np.empty((len(steps), *self.shape), dtype=self.dtype)
        fd = self._descriptor()
        i = 0
        while i < len(steps):
            j = i + 1
            while j < len(steps) and steps[j] == steps[j - 1] + 1:
                j += 1
            view = memoryview(out[i:j].reshape(-1).view(np.uint8))
            if os.preadv(fd, [view], self.offset + int(steps[i]) * size) != len(view):
                raise DatasetError(f"{self.path}: shorter than its header says; delete the cache entry")
            i = j
        return out

    def _descriptor(self) -> int:
        if self._fd is None or self._fd[0] != os.getpid():
            self._fd = (os.getpid(), os.open(self.path, os.O_RDONLY))
        return self._fd[1]

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_fd": None}

    def __del__(self) -> None:
        if self._fd is not None and self._fd[0] == os.getpid():
            os.close(self._fd[1])


def episode_index(spec: DatasetSpec) -> pl.DataFrame:
    """The index rows (``reel ls`` columns) of the closed, readable episodes of the spec's directories that its
    ``where`` selects.

    Files are named, never hidden: each file that is not used says why in one warning line (a ``.part``
    still being written, a foreign MCAP), and a corrupt or unreadable file, or two files claiming one episode
    id, refuse the dataset with the files named (``skip_corrupt`` builds from the rest of a dataset with
    corrupt files, saying what it skipped; duplicates are always refused: which copy is right is not ours to
    guess).
    """
    tables, refused = [], []
    for directory in spec.directories:
        if not directory.is_dir():
            raise DatasetError(f"dataset directory {directory} does not exist")
        index = scan(directory)
        selected = _where(index, spec.where, directory)
        unreadable = index.filter(pl.col("status") == "unreadable")  # no metadata for `where` to judge
        bad = pl.concat([unreadable, selected.filter(pl.col("status") == "corrupt")])
        for row in bad.iter_rows(named=True):
            line = f"{row['path']} is {row['status']}: {row['error']}"
            if "reel log check" not in line:
                line += f"; check it with `reel log check {row['path']}`"
            if spec.skip_corrupt:
                log.warning("skipped %s", line)
            else:
                refused.append(line)
        for row in _not_episodes(index).iter_rows(named=True):
            log.warning("not used: %s: %s (%s)", row["path"], row["status"], row["error"] or "no roboreel metadata")
        tables.append(selected.filter(pl.col("status") == "ok"))
    index = pl.concat(tables)
    for episode_id, paths in duplicate_ids(index).items():
        refused.append(f"episode id {episode_id!r} is claimed by {len(paths)} files: {', '.join(paths)}; keep one")
    if refused:
        for line in refused:
            log.warning("refused: %s", line)
        shown = " ".join(str(d) for d in spec.directories)
        hint = "" if spec.skip_corrupt else "; --skip-corrupt (data.skip_corrupt=true) builds from the rest"
        raise DatasetError(f"cannot build a dataset from {shown}: " + "; ".join(refused) + hint)
    if index.is_empty():
        shown = " ".join(str(d) for d in spec.directories)
        raise DatasetError(f"no episode of {shown} matches {spec.where!r} (see `reel ls {shown}`)")
    return index


def _where(index: pl.DataFrame, condition: str, directory: Path) -> pl.DataFrame:
    if not condition:
        return index
    try:
        return index.sql(f"SELECT * FROM self WHERE {condition}")
    except Exception as exc:  # polars names the column or the syntax
        raise DatasetError(f"where {condition!r} does not apply to the index of {directory}: {exc}") from exc


def _not_episodes(index: pl.DataFrame) -> pl.DataFrame:
    """Files that are not closed episodes: a ``.part``, a cut file, a foreign MCAP (the index leaves out the sidecar
    files beside an episode, which are annotations, not strays)."""
    return index.filter(pl.col("status").is_in(["incomplete", "foreign"]))


def episode_paths(spec: DatasetSpec) -> list[Path]:
    """The episodes ``episode_index`` selects, in name order."""
    return sorted(Path(p) for p in episode_index(spec)["path"])


def split_episodes(paths: list[Path], spec: DatasetSpec) -> tuple[list[Path], list[Path]]:
    order = np.random.default_rng(spec.seed).permutation(len(paths))
    n_val = min(len(paths) - 1, round(spec.val_fraction * len(paths))) if spec.val_fraction else 0
    if spec.val_fraction and n_val == 0 and len(paths) > 1:
        n_val = 1
    val = sorted(paths[i] for i in order[:n_val])
    return sorted(set(paths) - set(val)), val


def build_datasets(
    spec: DatasetSpec, cache_dir: str | Path, language: TextEncoder | None = None, stats: Stats | None = None
) -> tuple[EpisodeDataset, EpisodeDataset, Stats]:
    """Train and validation datasets, and the training statistics (or ``stats``: those of the model a run starts
    from, whose inputs must mean what they meant, ``Stats.widened`` by these episodes), from the cache (decoding
    what is new); with a text encoder, every sample carries its episode's instruction encoded."""
    cache = EpisodeCache(cache_dir)
    index = episode_index(spec)
    instructions = dict(zip(index["path"], index["language_instruction"], strict=True))
    tasks = dict(zip(index["path"], index["task_id"], strict=True))
    train_paths, val_paths = split_episodes(sorted(Path(p) for p in index["path"]), spec)
    train = [cache.load(p, spec) for p in train_paths]
    val = [cache.load(p, spec) for p in val_paths]
    _one_scene([*train_paths, *val_paths], [*train, *val], spec)
    stats = Stats.of(train) if stats is None else stats.widened(Stats.of(train))
    skills = 0
    if spec.skills:  # each step's skill and subgoal, from the episodes' skills sidecars
        for path, arrays in zip([*train_paths, *val_paths], [*train, *val], strict=True):
            arrays["skill"], arrays["subgoal_step"] = skill_labels(path, arrays["stamps"], spec.skills,
                                                                   spec.subgoal_horizon)  # fmt: skip
        skills = 1 + max(int(a["skill"].max()) for a in [*train, *val])
    distinct = tuple(sorted({instructions[str(p)] or "" for p in [*train_paths, *val_paths]})) if skills else ()
    sets = []
    for paths, arrays in ((train_paths, train), (val_paths, val)):
        texts = tuple(instructions[str(p)] or "" for p in paths) if skills else ()
        encoded = _instructions(paths, instructions, language)
        sets.append(EpisodeDataset(arrays, spec, stats, encoded, tuple(tasks[str(p)] for p in paths), skills,
                                   distinct, texts))  # fmt: skip
    return sets[0], sets[1], stats


#: The observations laid out object by object, by name: they mean the same only within one scene.
PER_OBJECT = ("objects", "objects_rel", "articulations")


def _one_scene(paths: list[Path], arrays: list[dict[str, np.ndarray]], spec: DatasetSpec) -> None:
    """Refuses episodes of scenes with other objects when the observations hold them slot by slot: the same
    number of values would mean other objects in other episodes, and a policy would learn nonsense silently
    (LIBERO-Object's ten tasks each have seven objects, a different seven)."""
    if not any(key in PER_OBJECT for key in spec.obs_keys):
        return
    scenes = [(path, tuple(a[SCENE].tolist())) for path, a in zip(paths, arrays, strict=True) if SCENE in a]
    other = next(((path, scene) for path, scene in scenes if scene != scenes[0][1]), None)
    if other is not None:
        (first, objects), (path, theirs) = scenes[0], other
        only = sorted(set(objects) ^ set(theirs))
        raise DatasetError(
            f"{first} and {path} are scenes of other objects ({', '.join(only[:4])}{' ...' if len(only) > 4 else ''} "
            f"in one only), and the observations {', '.join(k for k in spec.obs_keys if k in PER_OBJECT)} hold "
            "them object by object: train on one scene's episodes, or on cameras without those keys"
        )


def _instructions(paths: list[Path], instructions: dict[str, str], language: TextEncoder | None) -> np.ndarray | None:
    if language is None:
        return None
    texts = [instructions[str(p)] or "" for p in paths]
    blank = [str(p) for p, text in zip(paths, texts, strict=True) if not text.strip()]
    if blank:
        raise DatasetError(
            f"{blank[0]}: no language_instruction in its metadata, which a language-conditioned policy is trained "
            "on; leave language.encoder at none, or select other episodes"
        )
    return language.encode(texts) if texts else np.zeros((0, language.dim), np.float32)
