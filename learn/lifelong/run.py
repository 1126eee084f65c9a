"""A lifelong run: the protocol's stages trained and evaluated one after another, every result saved as it comes.

The run folder holds ``protocol.json`` (what it runs), a folder per stage and ``results.json``
(the success matrix, ``metrics.load_results``'s format, rewritten after every stage). A stage
folder holds its training run (``run/``, whose checkpoints are the evaluated points), one JSON
file per evaluation (``during/<task>/step-<N>.json``, ``after/<task>.json``), the checkpoint it
keeps (``kept``), LOTUS's library after it (``library.json``) and ``done`` once finished. The
evaluations' rollouts are recorded episodes under each checkpoint (``learn.evaluate``).

A run stopped anywhere, SIGKILL included, goes on from what it saved and gives the same
numbers: a stage trains in pieces, one a point, each resumed from the previous point's
checkpoint with its data stream restarted there (``train(until=...)``), whether or not the
process ran in between; every evaluation is seeded, and one already saved is read back, not
run again. The next stage starts from the kept checkpoint's weights and normalisation.

A base stage is trained once for the runs that share it (``Protocol.same_base``: twins, ER and
sequential or LOTUS and its frozen ablation, and the runs of a sweep over what only the later
stages read, such as the lifelong tasks' demonstrations): a run given such runs' folders copies
the first finished base stage that trained what this one would (the same base protocol, the
same training config, the same library), marking the copy ``adopted``. Seeded training on the
same data gives the same weights, so the copy is what an hour of training would have given.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shutil
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import polars as pl

from roboreel.control.tasks.registry import get_task, suite_members
from roboreel.replay.index import scan
from roboreel.schemas import skills

from ..config import TrainConfig
from ..data.cache import EpisodeCache
from ..data.dataset import PER_OBJECT
from ..errors import ConfigError
from ..evaluate import evaluate
from ..skills.config import DiscoverConfig
from ..skills.discover import Segmented, mid_level_segments
from ..skills.features import load_demonstrations
from ..train import train
from .library import LibrarySettings, SkillLibrary
from .protocol import Protocol
from .report import Report


@dataclass(frozen=True)
class Episode:
    path: Path
    episode_id: str
    task: str
    steps: int


def _write_json(path: Path, data: object) -> None:
    """Written whole or not at all: a killed run leaves the last complete file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(tmp, path)


def _control_steps(row: dict) -> int:
    """An episode's control steps, from its index row: the actions its robot applied (``<robot>/action``)."""
    return sum(t["count"] for t in row["topics"] if t["topic"] == f"{row['robot']}/action")


def _safe(task: str) -> str:
    return task.replace("/", "__")


def _trained_alike(config: dict) -> dict:
    """A training config without what differs between twins that train the same weights: the folder it writes and
    the name of its skills' sidecars (a run's own)."""
    data = {k: v for k, v in config["data"].items() if k != "skills"}
    return {k: v for k, v in config.items() if k != "out"} | {"data": data}


def finished(results: Path) -> bool:
    """Whether the run whose ``results.json`` this is has every stage of its protocol (the file is rewritten after
    each stage, so a stopped run's holds the stages done): only finished runs are a seed of a table."""
    data = json.loads(Path(results).read_text())
    protocol = Protocol(**data["protocol"])
    return len(data["stages"]) == len(protocol.plan(suite_members(protocol.suite)))


def kept_checkpoint(stage: Path) -> Path:
    """The checkpoint finished stage folder ``stage`` kept (its ``kept`` file names it)."""
    return stage / "run" / "checkpoints" / (stage / "kept").read_text().strip()


def one_scene(suite: str, stages: list[list[str]], obs_keys: tuple[str, ...]) -> None:
    """Refuses a suite whose tasks are scenes of other objects when the observations ``obs_keys`` hold them slot by
    slot (what a dataset of their episodes would refuse at the first stage), before anything is recorded."""
    keys = [k for k in obs_keys if k in PER_OBJECT]
    scenes = {t: sorted(o.name for o in get_task(t).objects) for stage in stages for t in stage}
    first = next(iter(scenes))
    other = next((t for t in scenes if scenes[t] != scenes[first]), None)
    if keys and other is not None:
        raise ConfigError(
            f"{suite}'s tasks are scenes of other objects ({first}: {', '.join(scenes[first])}; {other}: "
            f"{', '.join(scenes[other])}) and the observations {', '.join(keys)} hold them object by object: a "
            "low-dimensional policy cannot be shared by them; use cameras (--set data.cameras=...) without those keys"
        )


class LifelongRun:
    """``protocol`` run into ``out`` on the demonstrations of ``demos`` (a folder per task), each stage trained with
    the training config ``config`` (``lifelong_bc_rnn.yaml``, ``lifelong_lotus.yaml``) and its ``overrides``."""

    def __init__(
        self,
        out: Path,
        protocol: Protocol,
        tasks: list[str],
        demos: dict[str, Path],
        config: Path,
        overrides: list[str] = (),
        report: Report | None = None,
        bases: Sequence[Path] = (),
    ) -> None:
        self.out, self.protocol, self.config, self.overrides = Path(out), protocol, Path(config), list(overrides)
        self.stages = protocol.plan(tasks)
        self.demos, self.report, self.bases = demos, report or Report(), [Path(b) for b in bases]
        missing = [t for stage in self.stages for t in stage if t not in demos]
        if missing:
            raise ConfigError(f"no demonstrations of {missing[0]} were given")
        one_scene(protocol.suite, self.stages, TrainConfig.load(self.config, self.overrides).data.obs_keys)
        saved = self.out / "protocol.json"
        # read back through Protocol: a setting added since the run started takes its default, as it had then
        if saved.exists() and Protocol(**json.loads(saved.read_text())).to_dict() != protocol.to_dict():
            raise ConfigError(f"{self.out} holds a run of another protocol ({saved}); give another --out")
        _write_json(saved, protocol.to_dict())
        #: one decoded-episode cache for every stage's training and discovery: beside the demonstrations
        self.cache = Path(os.path.commonpath([str(Path(d).resolve()) for d in demos.values()])) / ".cache"
        self.source = "lotus-" + hashlib.blake2b(str(self.out.resolve()).encode(), digest_size=5).hexdigest()

    # --- data --------------------------------------------------------------------------------------------------

    def episodes(self, task: str, stage: int) -> list[Episode]:
        """The first successful demonstrations of ``task`` (by name) that a task of ``stage`` learns from."""
        index = scan(self.demos[task]).filter((pl.col("status") == "ok") & (pl.col("outcome") == "success"))
        rows = sorted(index.iter_rows(named=True), key=lambda r: Path(r["path"]).name)
        wanted = self.protocol.demos(stage)
        if len(rows) < wanted:
            raise ConfigError(f"{self.demos[task]} holds {len(rows)} successful demonstrations of {task}; stage "
                              f"{stage} learns from {wanted}: record more")  # fmt: skip
        return [Episode(Path(r["path"]), r["episode_id"], task, _control_steps(r)) for r in rows[:wanted]]

    def buffer(self, task: str, stage: int) -> list[Episode]:
        """ER's replay of ``task`` (learned in ``stage``): its first demonstrations making ``buffer_steps`` steps."""
        kept, steps = [], 0
        for episode in self.episodes(task, stage):
            if steps >= self.protocol.buffer_steps:
                break
            kept.append(episode)
            steps += episode.steps
        return kept

    def training_data(self, s: int) -> list[Episode]:
        data = [e for task in self.stages[s - 1] for e in self.episodes(task, s)]
        if self.protocol.replays:
            data += [e for t in range(1, s) for task in self.stages[t - 1] for e in self.buffer(task, t)]
        return data

    # --- the run -----------------------------------------------------------------------------------------------

    def run(self) -> dict:
        results = []
        for s, tasks in enumerate(self.stages, start=1):
            results.append(self.stage(s, tasks))
            self.write_results(results)
        return self.results(results)

    def results(self, stages: list[dict]) -> dict:
        sizes = [SkillLibrary.load(self.stage_dir(s) / "library.json").size for s in range(1, len(stages) + 1)
                 if (self.stage_dir(s) / "library.json").exists()]  # fmt: skip
        return {"stages": stages, "protocol": self.protocol.to_dict(), **({"skills": sizes} if sizes else {})}

    def write_results(self, stages: list[dict]) -> None:
        _write_json(self.out / "results.json", self.results(stages))

    def stage_dir(self, s: int) -> Path:
        return self.out / f"stage-{s}"

    def stage(self, s: int, tasks: list[str]) -> dict:
        root = self.stage_dir(s)
        data = self.training_data(s)
        _write_json(root / "data.json", {"tasks": list(tasks), "demonstrations": len(data),
                                         "steps": sum(e.steps for e in data)})  # fmt: skip
        settings = self.lotus_settings(s, data) if self.protocol.hierarchical else []
        init = [] if s == 1 else [f"init={self.kept(s - 1)}"]
        config = self.train_config(root / "run", data, [*settings, *init], s)
        if s == 1 and not (root / "done").exists():
            self.adopt(root, config)
        during = {task: [] for task in tasks}
        points = self.protocol.checkpoints(s)
        for i, step in enumerate(points):
            checkpoint = root / "run" / "checkpoints" / f"step-{step}"
            if not all((root / "during" / _safe(t) / f"step-{step}.json").exists() for t in tasks):
                with self.timed(root, "train"):
                    self.train_piece(config, points[i - 1] if i else None, step, f"stage {s}: training")
            for task in tasks:
                saved = root / "during" / _safe(task) / f"step-{step}.json"
                during[task].append(self.evaluated(root, saved, checkpoint, task, f"stage {s}, {task}, step {step}"))
        means = [sum(during[t][i] for t in tasks) / len(tasks) for i in range(len(points))]
        best = points[max(range(len(points)), key=means.__getitem__)]  # the first of equal ones
        (root / "kept").write_text(f"step-{best}\n")
        kept = root / "run" / "checkpoints" / f"step-{best}"
        earlier = [t for stage in self.stages[: s - 1] for t in stage]
        after = {t: self.evaluated(root, root / "after" / f"{_safe(t)}.json", kept, t, f"stage {s} kept, {t}")
                 for t in earlier}  # fmt: skip
        (root / "done").write_text("")
        return {"tasks": list(tasks), "during": during, "after": after}

    def adopt(self, root: Path, config: TrainConfig) -> None:
        """Replaces base stage folder ``root`` (begun or not) by a copy of the first of ``bases``' finished base
        stages that trained what ``config`` would: a protocol with the same base (``Protocol.same_base``), this
        training config but for where it is written and its skills' sidecar name, this library. Otherwise the
        stage is left to be trained here, and what kept each finished one from being copied is said."""
        library = root / "library.json"
        for base in self.bases:
            theirs, stage = base / "protocol.json", base / root.name
            if not (stage / "done").exists() or not theirs.exists():
                continue
            if not self.protocol.same_base(Protocol(**json.loads(theirs.read_text()))):
                differs = "protocol (not the same base stage)"
            elif _trained_alike(json.loads((stage / "run" / "config.json").read_text())) != _trained_alike(
                json.loads(config.to_json())
            ):
                differs = "training config (other settings or other demonstrations)"
            elif library.exists() != (stage / "library.json").exists() or (
                library.exists() and SkillLibrary.load(library) != SkillLibrary.load(stage / "library.json")
            ):
                differs = "library of skills"
            else:
                shutil.rmtree(root)
                shutil.copytree(stage, root)
                (root / "adopted").write_text(f"{stage.resolve()}\n")
                self.report.line(f"stage 1: copied from {stage} (the same training)")
                return
            self.report.line(f"stage 1: not copied from {stage}, whose {differs} is not this run's")

    def kept(self, s: int) -> Path:
        return kept_checkpoint(self.stage_dir(s))

    def train_config(self, out: Path, data: list[Episode], settings: list[str], s: int) -> TrainConfig:
        folders = sorted({str(e.path.parent) for e in data})
        ids = ", ".join(f"'{e.episode_id}'" for e in data)
        steps = self.protocol.steps(s)
        overrides = [
            f"data=[{','.join(folders)}]",
            f"data.where=outcome = 'success' AND episode_id IN ({ids})",
            f"out={out}",
            f"seed={self.protocol.seed}",
            f"cache={self.cache}",
            f"optim.steps={max(1, steps)}",
            f"checkpoint_every={max(1, steps)}",  # only the points: a resumed piece starts where a point is
            "rollout.every=0",
            *self.overrides,
            *settings,
        ]
        return TrainConfig.load(self.config, overrides)

    def train_piece(self, config: TrainConfig, previous: int | None, step: int, what: str) -> None:
        """The stage's training up to ``step``, from the previous point's checkpoint (none: from the start)."""
        out = Path(config.out)
        total = config.optim.steps
        self.report.work(what, previous or 0, total)
        progress = lambda done, loss: self.report.work(what, done, total)  # noqa: E731
        if previous is None:
            shutil.rmtree(out, ignore_errors=True)
            train(config, until=step, progress=progress)
            return
        checkpoints = out / "checkpoints"
        for later in checkpoints.glob("step-*"):  # what a killed piece left past its start goes
            if int(later.name.removeprefix("step-")) > previous:
                shutil.rmtree(later)
        (out / "latest").write_text(f"step-{previous}\n")
        train(config, resume=True, until=step, progress=progress)

    def evaluated(self, root: Path, saved: Path, checkpoint: Path, task: str, what: str) -> float:
        """The success rate of ``checkpoint`` on ``task``, read back from ``saved`` or measured and saved there (its
        time counted in stage folder ``root``)."""
        if saved.exists():
            return float(json.loads(saved.read_text())["success_rate"])
        p = self.protocol
        # the evaluation's rollouts go under the checkpoint; one a killed run began is done again from its start
        shutil.rmtree(checkpoint / "eval" / task, ignore_errors=True)
        done = 0

        def rolled(n: int) -> None:
            nonlocal done
            done += n
            self.report.work(f"{what}: rollouts", done, p.rollouts)

        rolled(0)
        budget = self.max_steps(task)
        with self.timed(root, "evaluate"):
            result = evaluate(checkpoint, task, seeds=(p.seed,), episodes=p.rollouts, max_steps=budget,
                              progress=rolled)  # fmt: skip
        _write_json(saved, {"task": task, "checkpoint": str(checkpoint), "success_rate": result.success_rate,
                            "rollouts": p.rollouts, "seed": p.seed, "max_steps": budget})  # fmt: skip
        self.report.line(f"{what}: {result.success_rate:.0%}")
        return result.success_rate

    def max_steps(self, task: str) -> int:
        """The control steps before a rollout of ``task`` fails."""
        p = self.protocol
        if not p.max_steps_factor:
            return p.max_steps
        stage = next(s for s, tasks in enumerate(self.stages, start=1) if task in tasks)
        lengths = [e.steps for e in self.episodes(task, stage)]
        return math.ceil(p.max_steps_factor * sum(lengths) / len(lengths))

    @contextlib.contextmanager
    def timed(self, root: Path, what: str) -> Iterator[None]:
        """Adds the CPU and wall seconds of the block to ``root/time.json`` (``<what>_cpu_s``, ``<what>_wall_s``):
        what a stage cost, over however many processes ran it (a piece a killed process began counts twice)."""
        cpu, wall = time.process_time(), time.perf_counter()
        yield
        path = root / "time.json"
        spent = json.loads(path.read_text()) if path.exists() else {}
        spent[f"{what}_cpu_s"] = spent.get(f"{what}_cpu_s", 0.0) + time.process_time() - cpu
        spent[f"{what}_wall_s"] = spent.get(f"{what}_wall_s", 0.0) + time.perf_counter() - wall
        _write_json(path, spent)

    # --- LOTUS -------------------------------------------------------------------------------------------------

    def lotus_settings(self, s: int, data: list[Episode]) -> list[str]:
        """The library after stage ``s`` (grown from the stage before, or read back when it was saved), its
        segments written as every training episode's skills sidecar, and the settings that train on it."""
        saved = self.stage_dir(s) / "library.json"
        new = [e for task in self.stages[s - 1] for e in self.episodes(task, s)]
        seen = [e for t in range(1, s + 1) for task in self.stages[t - 1] for e in self.episodes(task, t)]
        discovery = DiscoverConfig.load(self.config, [f"data=[{','.join(sorted({str(e.path.parent) for e in seen}))}]"])
        demonstrations = load_demonstrations([(e.path, e.episode_id) for e in seen], discovery.data,
                                             discovery.discovery, EpisodeCache(self.cache))  # fmt: skip
        by_id = {d.episode_id: d for d in demonstrations}
        if saved.exists():
            library = SkillLibrary.load(saved)
            touched = {k for e in new for k in library.skills[e.episode_id]}
        else:
            library = SkillLibrary.load(self.stage_dir(s - 1) / "library.json") if s > 1 else SkillLibrary()
            bounds = {e.episode_id: mid_level_segments(by_id[e.episode_id], discovery.discovery) for e in new}
            settings = LibrarySettings(discovery.discovery.max_skills, self.protocol.join_threshold, self.protocol.seed)
            frozen = self.protocol.algo == "lotus_frozen" and s > 1
            touched = library.add_stage({k: d.features for k, d in by_id.items()}, bounds, settings, frozen)
            library.save(saved)
        for e in data:
            segmented = Segmented(by_id[e.episode_id], library.segments[e.episode_id], library.skills[e.episode_id])
            skills.write_segments(skills.sidecar_path(e.path, self.source), e.episode_id, segmented.segments())
        trained = [] if s == 1 else [f"model.train_skills=[{','.join(str(k) for k in sorted(touched))}]"]
        origins = f"model.skill_origins=[{','.join(str(k) for k in library.origins)}]"
        return [f"data.skills={self.source}", f"model.open_skills={library.size}", origins, *trained]
