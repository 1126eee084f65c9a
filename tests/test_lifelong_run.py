"""`reel lifelong` end to end on a tiny protocol: real recordings, training, rollouts; killed and resumed alike.

The protocol is cut to two stages of suite_goal (two base tasks, one new), two demonstrations a
base task and one a new one, a few training steps and one short rollout an evaluation: the
success rates are all 0 at this size, so what is compared is what a rate cannot hide, the
weights each stage kept and the library of skills.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from safetensors.torch import load_file

from roboreel.cli.main import main as reel
from roboreel.learn.lifelong.library import SkillLibrary
from roboreel.learn.lifelong.run import finished
from roboreel.learn.lifelong.usage import Rollout, TaskUsage, usage
from roboreel.replay.index import scan

TINY = ["--suite", "suite_goal", "--base-tasks", "2", "--stages", "2", "--base-demos", "2", "--lifelong-demos", "1",
        "--points", "2", "--rollouts", "1", "--max-steps-factor", "0.1", "--base-steps", "6", "--lifelong-steps", "4",
        "--set", "model.rnn_hidden=16", "--set", "model.meta_hidden=[32]", "--set", "model.goal_hidden=[16]",
        "--set", "model.max_skills=12", "--set", "optim.batch_size=16"]  # fmt: skip
#: the same protocol for ER and sequential (a BC-RNN: no skills, no meta-controller)
TINY_FLAT = [*TINY[: TINY.index("--set")], "--set", "model.rnn_hidden=16", "--set", "optim.batch_size=16"]


def _kept_weights(run: Path) -> list[str]:
    """A digest of each stage's kept checkpoint's weights."""
    digests = []
    for stage in sorted(run.glob("stage-*")):
        weights = load_file(stage / "run" / "checkpoints" / (stage / "kept").read_text().strip() / "model.safetensors")
        digest = hashlib.blake2b(digest_size=8)
        for name in sorted(weights):
            digest.update(name.encode() + weights[name].numpy().tobytes())
        digests.append(digest.hexdigest())
    return digests


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("lifelong") / "a"
    assert reel(["lifelong", *TINY, "--algo", "lotus", "--out", str(out)]) == 0
    return out


def test_a_run_writes_the_success_matrix_the_library_and_the_tables(uninterrupted):
    run = uninterrupted / "lotus" / "seed-0"
    results = json.loads((run / "results.json").read_text())
    first, second = results["stages"]
    assert first["tasks"] == ["suite_goal/put_bowl_on_plate", "suite_goal/put_cube_on_plate"] and first["after"] == {}
    assert all(len(curve) == 2 for curve in first["during"].values()), "two points: before training and after"
    assert set(second["after"]) == set(first["tasks"]), "stage 2's kept model evaluated on every earlier task"
    library = SkillLibrary.load(run / "stage-2" / "library.json")
    assert results["skills"] == library.sizes and len(library.sizes) == 2 and library.sizes[0] >= 2
    rollouts = list((run / "stage-1" / "run" / "checkpoints" / "step-0" / "eval").rglob("*.mcap"))
    assert len(rollouts) == 2, "every evaluation's rollouts are recorded episodes"
    assert (run / "success.png").stat().st_size > 0
    for task in first["tasks"]:  # each task's rollouts fail after 0.1 x its demonstrations' mean length
        folder = uninterrupted / "demos" / task.replace("/", "__")
        rows = scan(folder).to_dicts()
        lengths = [sum(t["count"] for t in r["topics"] if t["topic"] == "panda/action") for r in rows]
        saved = json.loads((run / "stage-1" / "during" / folder.name / "step-0.json").read_text())
        assert saved["max_steps"] == math.ceil(0.1 * sum(lengths) / len(lengths)) and saved["max_steps"] > 10
    assert "| lotus |" in (uninterrupted / "metrics.md").read_text() and (uninterrupted / "metrics.csv").exists()
    assert reel(["lifelong", "metrics", str(run / "results.json"), "--json"]) == 0


def test_resume_keeps_the_mask_and_the_library(uninterrupted):
    from roboreel.learn.checkpoint import load_checkpoint

    run = uninterrupted / "lotus" / "seed-0"
    sizes = SkillLibrary.load(run / "stage-2" / "library.json").sizes
    for s, size in enumerate(sizes, start=1):
        stage = run / f"stage-{s}"
        model = load_checkpoint(stage / "run" / "checkpoints" / (stage / "kept").read_text().strip()).model
        assert model.open.tolist() == [True] * size + [False] * (12 - size), f"stage {s} opens its library's skills"
    before = (run / "stage-1" / "library.json").read_bytes()
    assert reel(["lifelong", *TINY, "--algo", "lotus", "--out", str(uninterrupted)]) == 0, "a finished run again"
    assert (run / "stage-1" / "library.json").read_bytes() == before


def test_a_killed_run_resumes_to_the_same_results(uninterrupted, tmp_path):
    out = tmp_path / "b"
    shutil.copytree(uninterrupted / "demos", out / "demos")  # the same demonstrations; nothing else
    argv = [sys.executable, "-m", "roboreel.cli.main", "lifelong", *TINY, "--algo", "lotus", "--out", str(out)]
    process = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    marker = out / "lotus" / "seed-0" / "stage-2" / "during" / "suite_goal__put_cube_in_basket" / "step-0.json"
    deadline = time.monotonic() + 300
    while not marker.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    assert marker.exists() and not (out / "lotus" / "seed-0" / "stage-2" / "done").exists(), "killed in stage 2"
    assert not finished(out / "lotus" / "seed-0" / "results.json"), "a stopped run is no seed of the tables"
    assert reel(["lifelong", *TINY, "--algo", "lotus", "--out", str(out)]) == 0
    assert finished(out / "lotus" / "seed-0" / "results.json")
    a, b = uninterrupted / "lotus" / "seed-0", out / "lotus" / "seed-0"
    assert (
        json.loads((a / "results.json").read_text())["stages"] == json.loads((b / "results.json").read_text())["stages"]
    )
    assert _kept_weights(a) == _kept_weights(b), "the same weights kept at every stage"
    assert SkillLibrary.load(a / "stage-2" / "library.json") == SkillLibrary.load(b / "stage-2" / "library.json")


def test_the_experiment_writes_its_table_from_the_result_files_it_keeps_once_the_work_folder_is_gone(
    uninterrupted, tmp_path
):
    work = tmp_path / "work"
    work.mkdir()
    (work / "suite_goal").symlink_to(uninterrupted)
    out = tmp_path / "lotus.md"
    script = Path(__file__).resolve().parents[1] / "experiments" / "lotus.py"
    kept = tmp_path / "kept"
    argv = [sys.executable, str(script), "--suites", "suite_goal", "--seeds", "0", "--measure-only", "--work",
            str(work), "--kept", str(kept), "--out", str(out), "--lifelong-demos", "1"]  # fmt: skip
    subprocess.run(argv, check=True, capture_output=True)
    text = out.read_text()
    run = uninterrupted / "lotus" / "seed-0"
    sizes = " / ".join(map(str, json.loads((run / "results.json").read_text())["skills"]))
    assert f"| lotus | 0.00 ± 0.00 | 0.00 ± 0.00 | 0.00 ± 0.00 | 1 | {sizes} |" in text
    assert "| er | not measured yet |" in text and "| er | 25 | not measured yet | - |" in text
    assert "| lotus | 1 | 0.00 ± 0.00 | 0: 0.00 |" in text, "data efficiency: LOTUS with 1 demonstration, seed 0"
    assert "| lotus | 0 | 1 | 4 (" in text and "| lotus | 0 | 2 | 5 (" in text, "two a base task, one more"
    copied = sorted(str(p.relative_to(kept)) for p in kept.rglob("*") if p.is_file())
    assert "suite_goal/lotus/seed-0/results.json" in copied and "suite_goal/lotus/seed-0/stage-2/time.json" in copied
    assert not [p for p in copied if p.endswith((".mcap", ".safetensors"))], "the result files only, not the run"
    (work / "suite_goal").unlink()  # the work folder lost: the kept copies still make the same table
    subprocess.run(argv, check=True, capture_output=True)
    assert out.read_text() == text


def test_the_skills_the_kept_models_ran_on_earlier_tasks_are_read_from_their_rollouts(uninterrupted, capsys):
    run = uninterrupted / "lotus" / "seed-0"
    results = json.loads((run / "results.json").read_text())
    found = usage(run)
    assert [(u.stage, u.task) for u in found] == [(2, t) for t in results["stages"][0]["tasks"]]
    for u in found:
        assert u.learned == 1 and u.opened == results["skills"][0] and len(u.rollouts) == 1, "one rollout each"
        assert u.rollouts[0].success == (results["stages"][1]["after"][u.task] == 1.0)
        ran = u.rollouts[0].skills
        assert ran and len(set(ran)) == len(ran) and all(0 <= k < results["skills"][1] for k in ran)
        assert (u.later() == list(u.rollouts)) == any(k >= u.opened for k in ran)
    assert reel(["lifelong", "skills", str(run), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert [(p["task"], p["rollouts"][0]["skills"]) for p in printed] == [(u.task, list(u.rollouts[0].skills))
                                                                          for u in found]  # fmt: skip
    assert reel(["lifelong", "skills", str(run)]) == 0 and "ran a later skill" in capsys.readouterr().out
    assert reel(["lifelong", "skills", str(uninterrupted)]) == 2
    assert "holds no results.json" in " ".join(capsys.readouterr().err.split())


def test_an_earlier_tasks_rollouts_are_split_by_whether_they_ran_a_skill_opened_after_it():
    rollouts = (Rollout(True, (0, 1)), Rollout(False, (0, 3)), Rollout(False, (2,)), Rollout(True, (1,)))
    u = TaskUsage(stage=3, task="t", learned=1, opened=2, rollouts=rollouts)
    assert u.later() == [rollouts[1], rollouts[2]] and u.earlier_only() == [rollouts[0], rollouts[3]]


def test_a_suite_of_scenes_with_other_objects_is_refused_before_anything_is_recorded(tmp_path, capsys):
    out = tmp_path / "object"
    argv = ["lifelong", "--suite", "libero_object", "--algo", "er", "--out", str(out), "--base-demos", "1"]
    assert reel(argv) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "libero_object's tasks are scenes of other objects" in err and "objects" in err
    assert not list(out.rglob("*.mcap")), "nothing recorded"


def test_the_frozen_ablation_copies_lotus_finished_base_stage_and_trains_its_own_when_settings_differ(
    uninterrupted, tmp_path
):
    out = tmp_path / "c"
    shutil.copytree(uninterrupted / "demos", out / "demos")
    assert reel(["lifelong", *TINY, "--algo", "lotus,lotus_frozen", "--out", str(out)]) == 0
    lotus, frozen = out / "lotus" / "seed-0", out / "lotus_frozen" / "seed-0"
    assert (frozen / "stage-1" / "adopted").read_text().strip() == str((lotus / "stage-1").resolve())
    assert (frozen / "stage-1" / "time.json").read_bytes() == (lotus / "stage-1" / "time.json").read_bytes(), (
        "not trained or evaluated again"
    )
    ours, theirs = (json.loads((run / "results.json").read_text())["stages"] for run in (frozen, lotus))
    assert ours[0] == theirs[0] and _kept_weights(frozen)[0] == _kept_weights(lotus)[0]
    assert not (frozen / "stage-2" / "adopted").exists(), "only the base stage is shared"
    shutil.rmtree(frozen)  # with a batch size of its own, the twin's base stage is not what this one trains
    argv = ["lifelong", *TINY, "--set", "optim.batch_size=8", "--algo", "lotus_frozen"]
    assert reel([*argv, "--out", str(out)]) == 0
    assert (frozen / "stage-1" / "done").exists() and not (frozen / "stage-1" / "adopted").exists()


def test_a_sweep_over_the_lifelong_demonstrations_copies_the_base_stage_of_another_out_given_the_same_demos(
    uninterrupted, tmp_path, capsys
):
    demos = tmp_path / "demos"
    shutil.copytree(uninterrupted / "demos", demos)
    one, two, other = tmp_path / "one", tmp_path / "two", tmp_path / "other"
    shared = ["lifelong", *TINY_FLAT, "--algo", "sequential", "--demos", str(demos)]
    assert reel([*shared, "--out", str(one)]) == 0
    assert reel([*shared, "--lifelong-demos", "2", "--out", str(two), "--base-from", str(one)]) == 0
    a, b = one / "sequential" / "seed-0", two / "sequential" / "seed-0"
    assert (b / "stage-1" / "adopted").read_text().strip() == str((a / "stage-1").resolve())
    assert (b / "stage-1" / "time.json").read_bytes() == (a / "stage-1" / "time.json").read_bytes(), "not trained"
    assert _kept_weights(b)[0] == _kept_weights(a)[0] and not (b / "stage-2" / "adopted").exists()
    learned = [json.loads((run / "stage-2" / "data.json").read_text())["demonstrations"] for run in (a, b)]
    assert learned == [1, 2], "the later stage learns from its own number of demonstrations"
    new_task = json.loads((a / "stage-2" / "data.json").read_text())["tasks"][0]
    index = scan(demos / new_task.replace("/", "__"))
    assert (index["outcome"] == "success").sum() == 2, "the shared folder got the one demonstration it lacked"
    assert not (one / "demos").exists() and not (two / "demos").exists(), "--demos is where they are"
    capsys.readouterr()
    assert reel([*shared, "--out", str(other), "--base-from", str(tmp_path / "nowhere")]) == 2
    assert f"--base-from {tmp_path / 'nowhere'}: no such folder" in " ".join(capsys.readouterr().err.split())
    assert reel([*shared, "--base-steps", "4", "--out", str(other), "--base-from", str(one)]) == 0
    assert not ((other / "sequential" / "seed-0" / "stage-1") / "adopted").exists()
    said = " ".join(capsys.readouterr().out.split())
    assert f"not copied from {a / 'stage-1'}, whose protocol (not the same base stage)" in said
