"""BUDS on the five-step kitchen task: skill discovery against the scripted expert's phases, and the policies.

Records the scripted expert's demonstrations of ``kitchen`` at the default speed (unless the
work folder holds enough; each writes its phases beside it; DART-perturbed with ``--perturb``,
the shipped low-dim recipe's data), then runs ``reel discover`` with
``learn/configs/buds_kitchen.yaml`` as shipped, with the change-point baseline
(``discovery.segmenter=changepoint``) and for each fixed number of skills K, and tabulates
the adjusted Rand index of each against the expert's phases. Then it trains, with the same
budget on the same demonstrations, the flat BC-RNN (``bc_rnn_lowdim.yaml``), HBC on the
expert's phases (``hbc_kitchen.yaml``), BUDS on each discovery run (``buds_kitchen.yaml``
with ``data.skills`` its id), and evaluates each with ``reel eval`` (seeds x rollouts),
in that order, so the rows that matter most are measured first. Everything goes to
``experiments/results/buds_kitchen.md``. A discovery run is reused when its sidecars are
there (its id is a hash of its settings and the episodes), a trained run when it finished,
an evaluation when it is newer than its run, so a stopped run resumes.

    python experiments/buds_kitchen.py --demos 100 --perturb 0.003,0.01,0.5
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import json
import sys
import time
from pathlib import Path

from common import ROOT, kept_notes, reel

from roboreel.replay.index import episodes_in

CONFIG = ROOT / "learn" / "configs" / "buds_kitchen.yaml"
KS = (1, 3, 6, 9, 11)
#: The heading of the notes under the tables (what the numbers say), which a rerun keeps.
NOTES = "## Reading"


def record(demos: Path, wanted: int, perturb: str = "", task: str = "kitchen") -> None:
    """Record what ``demos`` lacks of ``wanted`` demonstrations of ``task``; ``perturb`` (POS,ROT,CORR):
    DART-perturbed."""
    have = len(episodes_in(demos)) if demos.exists() else 0
    noise = []
    if perturb:
        position, rotation, correlation = perturb.split(",")
        noise = ["--perturb-position", position, "--perturb-rotation", rotation, "--perturb-correlation", correlation]
    if have < wanted:
        reel("record", "--task", task, "--device", "scripted", "--episodes", str(wanted - have),
             "--seed", str(have), "--out", str(demos), *noise)  # fmt: skip


def discovered(demos: Path | list[Path], settings: list[str], work: Path, run: bool = True) -> dict | None:
    """``reel discover --json`` with ``settings`` on ``demos`` (one folder, or several sharing one partition),
    saved in ``work`` (reused when its sidecars are); None where it was not saved and ``run`` is False."""
    folders = demos if isinstance(demos, list) else [demos]
    what = "-".join(s.replace("discovery.", "").replace("=", "") for s in settings or ["default"])
    shipped = hashlib.blake2b(CONFIG.read_bytes(), digest_size=4).hexdigest()  # a changed config: discovered again
    saved = work / f"discover-{'+'.join(f.name for f in folders)}-{shipped}-{what}.json"
    if saved.exists():
        answer = json.loads(saved.read_text())
        if all(Path(p).exists() for p in answer["sidecars"]):
            return answer
    if not run:
        return None
    overrides = [a for s in settings for a in ("--set", s)]
    answer = json.loads(reel("discover", *map(str, folders), "--config", str(CONFIG), *overrides, "--json",
                             capture=True))  # fmt: skip
    saved.write_text(json.dumps(answer))
    return answer


def evaluation_of(run: Path, args: argparse.Namespace, task: str = "kitchen") -> Path:
    """Where the evaluation of ``run`` on ``task`` with ``args``'s seeds, rollouts and step budget is kept (a rerun
    resumes); ``kitchen``'s, this experiment's own, is named without its task."""
    on = "" if task == "kitchen" else "-" + task.replace("/", "__")
    return run / f"experiment-eval{on}-{args.seeds}x{args.episodes}-{args.max_steps}.json"


def measured(run: Path, args: argparse.Namespace, task: str = "kitchen") -> dict | None:
    """What an earlier run of this experiment measured of ``run`` on ``task``, if it did."""
    timing, evaluated = run / "experiment.json", evaluation_of(run, args, task)
    if not (timing.exists() and evaluated.exists()):
        return None
    return {"train_s": json.loads(timing.read_text())["train_s"], **json.loads(evaluated.read_text())}


def trained(run: Path, config: str, data: list[Path], args: argparse.Namespace, more: tuple[str, ...] = ()) -> None:
    """Train ``config`` on the ``data`` folders into ``run`` with ``args``'s budget and the ``more`` settings,
    unless a finished run is there; its time goes to ``run/experiment.json``."""
    folders = str(data[0]) if len(data) == 1 else "[" + ",".join(map(str, data)) + "]"
    settings = [f"data={folders}", f"out={run}", f"optim.steps={args.steps}", f"rollout.max_steps={args.max_steps}",
                f"rollout.every={args.select_every}", f"rollout.start={args.select_every}", *more]  # fmt: skip
    timing = run / "experiment.json"
    if not ((run / "latest").exists() and (run / "latest").read_text().strip() == f"step-{args.steps}"
            and timing.exists()):  # fmt: skip
        start = time.perf_counter()
        overrides = [a for setting in settings for a in ("--set", setting)]
        reel("train", "--config", str(ROOT / "learn" / "configs" / config), *overrides)
        timing.write_text(json.dumps({"train_s": time.perf_counter() - start}) + "\n")


def evaluated(run: Path, args: argparse.Namespace, task: str = "kitchen") -> dict | None:
    """``reel eval --json`` of ``run`` on ``task`` (kept, and reused while newer than the run)."""
    saved, timing = evaluation_of(run, args, task), run / "experiment.json"
    if not saved.exists() or saved.stat().st_mtime < timing.stat().st_mtime:
        seeds = ",".join(str(s) for s in range(args.seeds))
        saved.write_text(reel("eval", str(run), "--task", task, "--episodes", str(args.episodes), "--seeds", seeds,
                              "--max-steps", str(args.max_steps), "--json", capture=True))  # fmt: skip
    return measured(run, args, task)


def policy(run: Path, config: str, demos: Path, args: argparse.Namespace, more: tuple[str, ...] = ()) -> dict | None:
    """Train ``config`` on ``demos`` into ``run`` (selection rollouts on kitchen) and evaluate it on kitchen."""
    trained(run, config, [demos], args, ("rollout.task=kitchen", "rollout.episodes=10", *more))
    return evaluated(run, args)


def policy_row(name: str, demonstrations: str, result: dict | None) -> str:
    if result is None:
        return f"| {name} | {demonstrations} | - | not measured yet | - | - |"
    per_seed = ", ".join(f"{s['success_rate']:.0%}" for s in result["per_seed"])
    reasons = collections.Counter(r for s in result["per_seed"] for r in s.get("reasons", []) if "ran out" in r)
    why = "; ".join(f"{n}: {r.split(' with ')[-1]}" for r, n in reasons.most_common(2)) or "-"
    return (f"| {name} | {demonstrations} | {result['train_s']:.0f} | {per_seed} | **{result['success_rate']:.1%} ± "
            f"{result['std']:.1%}** | {why} |")  # fmt: skip


def row(name: str, answer: dict | None) -> str:
    if answer is None:
        return f"| {name} | - | - | not measured yet | - |"
    demonstrations = answer["demonstrations"].values()
    segments = sum(len(d["segments"]) for d in demonstrations) / len(demonstrations)
    ari = f"{answer['ari_mean']:.3f} ± {answer['ari_std']:.3f}" if answer["ari"] else "-"
    return f"| {name} | {answer['skills']} | {segments:.1f} | {ari} | `{answer['run_id']}` |"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--demos", type=int, default=100)
    parser.add_argument("--steps", type=int, default=20000, help="training steps of every policy (the same budget)")
    parser.add_argument("--select-every", type=int, default=5000, help="steps between selection rollouts (10 each)")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=20, help="rollouts per seed")
    parser.add_argument("--max-steps", type=int, default=1500, help="control steps before a rollout fails (the "
                        "expert takes about 1,050)")  # fmt: skip
    parser.add_argument(
        "--perturb",
        default="",
        metavar="POS,ROT,CORR",
        help="DART-perturbed demonstrations (`reel record --perturb-*`: noise std in m and rad, its "
        "correlation), recorded to a folder of their own, for everything",
    )
    parser.add_argument(
        "--only",
        nargs="*",
        default=None,
        metavar="ROW",
        help="train and evaluate only these policies (bc_rnn, hbc_expert, buds, buds_changepoint, "
        "buds_k1 ...); the table keeps what earlier runs measured",
    )
    parser.add_argument("--work", type=Path, default=ROOT / "experiments" / "work" / "buds_kitchen")
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results" / "buds_kitchen.md")
    args = parser.parse_args(argv)
    folder = "demos" + (f"-perturbed-{args.perturb.replace(',', '-')}" if args.perturb else "")
    demos = args.work / folder
    described = f"DART-perturbed ({args.perturb})" if args.perturb else "clean"
    args.work.mkdir(parents=True, exist_ok=True)
    record(demos, args.demos, args.perturb)
    runs = [
        ("buds", "BUDS (agglomeration), at most 8 skills: the shipped config", []),
        ("buds_changepoint", "change points (`ruptures`), at most 8 skills", ["discovery.segmenter=changepoint"]),
    ]
    runs += [(f"buds_k{k}", f"BUDS, K = {k}", [f"discovery.skills={k}"]) for k in KS]  # fmt: skip
    runs.append(("buds_fusion", "BUDS on the fusion model's features (cameras and proprioception)",
                 ["discovery.features=fusion"]))  # fmt: skip
    notes = kept_notes(args.out, NOTES)
    flags = f" --perturb {args.perturb}" if args.perturb else ""
    lines = [
        "# BUDS on the kitchen task: skills found against the expert's phases",
        "",
        f"`python experiments/buds_kitchen.py --demos {args.demos}{flags}`: {args.demos} scripted demonstrations of "
        f"`kitchen` ({described}; stove on, pot on the stove, butter in the pot, pot to the serving area, stove off) "
        "at the default speed, each with the expert's phases beside it (one per step of its plan); `reel discover "
        "DEMOS --config learn/configs/buds_kitchen.yaml [--set ...]`. ARI: the adjusted Rand index of the discovered "
        "segments against the expert's phases, per demonstration, mean ± std (1: the same boundaries).",
        "",
        "## Segmentation",
        "",
        "| discovery | skills found | segments a demonstration | ARI | run |",
        "| --- | --- | --- | --- | --- |",
    ]
    found = {}
    for key, name, settings in runs:
        # the fusion model's (minutes of rendering and training) only when its row is wanted or nothing is named
        costly = "discovery.features=fusion" in settings and args.only is not None and key not in args.only
        found[key] = discovered(demos, settings, args.work, run=not costly)
        lines.append(row(name, found[key]))
        args.out.write_text("\n".join([*lines, "", *notes]) + "\n")
    lines += ["", "## Policies", "",
              f"Each trained for {args.steps:,} steps on the same demonstrations (the successful ones), the checkpoint "
              f"chosen by 10 selection rollouts every {args.select_every:,} steps, then `reel eval --seeds "
              f"0..{args.seeds - 1} --episodes {args.episodes} --max-steps {args.max_steps}`. BUDS rows: "
              "`buds_kitchen.yaml` with `data.skills` the discovery run of the same name above.", "",
              "| policy | demonstrations | train (s) | success per seed | mean ± std | left unmet (most common) |",
              "| --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    # a policy's folder: its row and, for a BUDS row, the discovery run its segments come from (a new config, a new run)
    policies = [
        # acting on what the hierarchical ones see, as they do (their configs' obs_keys, gmm_acting: sample), so only
        # the hierarchy differs
        (
            "bc_rnn",
            "flat BC-RNN (`bc_rnn_lowdim.yaml`, sampling)",
            "bc_rnn_lowdim.yaml",
            ("model.gmm_acting=sample", "data.obs_keys=[gripper,ee_pos,ee_quat,objects,objects_rel,articulations]"),
        ),
        ("hbc_expert", "HBC on the expert's phases (`hbc_kitchen.yaml`)", "hbc_kitchen.yaml", ()),
    ]
    policies += [(key, name.split(":")[0], "buds_kitchen.yaml", (f"data.skills={found[key]['run_id']}",))
                 for key, name, _ in runs if found[key] is not None]  # fmt: skip
    for key, label, config, more in policies:
        run = args.work / "runs" / folder / "-".join([key, *[m.split("=")[1] for m in more if "data.skills" in m]])
        wanted = args.only is None or key in args.only
        result = policy(run, config, demos, args, more) if wanted else measured(run, args)
        lines.append(policy_row(label, described, result))
        args.out.write_text("\n".join([*lines, "", *notes]) + "\n")
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
