"""``reel train`` as a user meets it: bad settings are one line and leave no run folder; the curves are a rerun
recording (verified by rerun itself), a CSV and a matplotlib PNG; the live web viewer listens on loopback only; a run
that rolls out while training acts with the checkpoint that succeeded most."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from roboreel.cli.main import main as reel
from roboreel.learn.acting import run_checkpoint
from roboreel.learn.checkpoint import load_checkpoint
from roboreel.learn.config import TrainConfig
from roboreel.learn.curves import COLUMNS, TrainingLog, plot_curves, serve_web
from roboreel.learn.selection import best_of
from roboreel.learn.train import train, weights_digest
from roboreel.replay.index import episodes_in

ROOT = Path(__file__).resolve().parents[1]
LOWDIM = str(ROOT / "learn/configs/bc_rnn_lowdim.yaml")
RERUN = [sys.executable, "-m", "rerun_cli"]


def rrd_rows(path: Path) -> dict[str, int]:
    """Entity path -> rows logged, from ``rerun rrd print -v``."""
    done = subprocess.run([*RERUN, "rrd", "print", "-v", str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    rows: dict[str, int] = {}
    for line in done.stdout.splitlines():
        if line.startswith("Chunk(") and " rows " in line:
            count = int(line.split(" with ")[1].split()[0])
            entity = line.split(" - ")[1]
            rows[entity] = rows.get(entity, 0) + count
    return rows


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("optim.steps=abc", "--set optim.steps=abc: optim.steps takes an int >= 1, got 'abc'"),
        ("optim.steps=-3", "--set optim.steps=-3: optim.steps takes an int >= 1, got -3"),
        ("optim.lr=0", "--set optim.lr=0: optim.lr takes a number > 0, got 0"),
        ("optim.batch_size=2.5", "--set optim.batch_size=2.5: optim.batch_size takes an int >= 1, got 2.5"),
        ("data.history=0", "--set data.history=0: data.history takes an int >= 1, got 0"),
        ("data.val_fraction=1", "--set data.val_fraction=1: data.val_fraction takes a number in [0, 1), got 1"),
        ("model.head=mdn", "--set model.head=mdn: model.head takes one of gmm, deterministic, got 'mdn'"),
        ("model.sequence_loss=2", "--set model.sequence_loss=2: model.sequence_loss takes true or false, got 2"),
        ("data.obs_keys=ee_pos", "--set data.obs_keys=ee_pos: data.obs_keys takes a list of strings, got 'ee_pos'"),
    ],
)
def test_a_bad_setting_is_one_line_naming_key_value_and_type_and_writes_nothing(
    dataset_dir, tmp_path, capsys, setting, message
):
    out = tmp_path / "run"
    assert reel(["train", "--config", LOWDIM, "--set", f"data={dataset_dir}", "--set", f"out={out}",
                 "--set", setting]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert err.endswith(f"error: {message}") and "\n" not in err
    assert not out.exists()


def test_a_training_that_fails_leaves_no_run_folder(dataset_dir, tmp_path, capsys):
    out = tmp_path / "run"
    base = ["train", "--config", LOWDIM, "--set", f"out={out}", "--set", "data.obs_keys=[joint_pos, ee_pos]",
            "--set", "model.rnn_hidden=8", "--set", "data.history=2", "--set", "optim.batch_size=8",
            "--set", "model.head=deterministic"]  # fmt: skip
    assert reel([*base, "--set", f"data={tmp_path / 'nothing'}"]) == 2
    assert "does not exist" in capsys.readouterr().err and not out.exists()
    # past reading the data and building the model: the loss overflows on the second step, before any checkpoint
    assert reel([*base, "--set", f"data={dataset_dir}", "--set", "optim.lr=1e30"]) == 2
    assert "the loss became" in capsys.readouterr().err and not out.exists()


def test_training_writes_its_curves_to_a_rerun_recording_a_csv_and_a_plot(dataset_dir, tmp_path):
    run = tmp_path / "run"
    config = TrainConfig.load(LOWDIM, [f"data={dataset_dir}", f"out={run}", "data.obs_keys=[joint_pos, ee_pos]",
                                       "model.rnn_hidden=8", "data.history=2", "optim.batch_size=8", "optim.steps=30",
                                       "log_every=10", "data.val_fraction=0.5"])  # fmt: skip
    result = train(config)
    assert result.recording == run / "train.rrd"
    verified = subprocess.run([*RERUN, "rrd", "verify", str(result.recording)], capture_output=True, text=True,
                              timeout=120)  # fmt: skip
    assert verified.returncode == 0, verified.stderr[-2000:]
    rows = rrd_rows(result.recording)
    assert rows["/loss/train"] == rows["/optim/lr"] == rows["/optim/grad_norm"] == 30  # every step
    assert rows["/loss/val"] == 3  # every log_every steps
    with open(run / "loss.csv") as f:
        logged = list(csv.DictReader(f))
    assert [int(r["step"]) for r in logged] == [10, 20, 30] and tuple(logged[0]) == COLUMNS
    assert float(logged[0]["lr"]) > float(logged[-1]["lr"]) > 0 and float(logged[0]["grad_norm"]) > 0

    image = cv2.imread(str(run / "loss.png"))
    assert image is not None and image.shape[:2] == (700, 800)
    orange, blue = np.array([14, 127, 255]), np.array([180, 119, 31])  # matplotlib's tab:orange, tab:blue (BGR)
    assert (np.abs(image.astype(int) - orange).sum(-1) < 30).sum() > 200, "the training curve is drawn"
    assert (np.abs(image.astype(int) - blue).sum(-1) < 30).sum() > 100, "so is the validation curve"
    assert plot_curves(run / "loss.csv", tmp_path / "again.png") == [
        "train", "validation", "gradient norm (before clipping)", "learning rate"]  # fmt: skip


def test_a_run_from_before_lr_and_grad_norm_were_logged_gains_the_columns_on_resume(tmp_path):
    (tmp_path / "loss.csv").write_text("step,train_loss,val_loss\n10,1.5,\n20,1.25,1.5\n")
    log = TrainingLog(tmp_path, start_step=20)
    log.row(30, 1.0, None, 1e-3, 2.0)
    log.close()
    with open(tmp_path / "loss.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["train_loss"] for r in rows] == ["1.5", "1.25", "1"] and rows[1]["val_loss"] == "1.5"
    assert rows[0]["lr"] == "" and rows[2]["lr"] == "0.001" and (tmp_path / "train-from-20.rrd").exists()


def _listening(port: int) -> list[str]:
    """The local addresses listening on ``port`` (from /proc/net/tcp, hex ip:port, IPv4)."""
    addresses = []
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        ip, hex_port = local.split(":")
        if state == "0A" and int(hex_port, 16) == port:  # LISTEN
            addresses.append(".".join(str(int(ip[i : i + 2], 16)) for i in (6, 4, 2, 0)))
    return addresses


def test_the_served_web_viewer_listens_on_loopback_only_and_takes_the_live_curves(dataset_dir, tmp_path):
    process, url, page = serve_web()
    try:
        grpc = int(url.rsplit(":", 1)[1].split("/")[0])
        web = int(page.split(":")[2].split("/")[0])
        assert _listening(grpc) == ["127.0.0.1"] and _listening(web) == ["127.0.0.1"]
        config = TrainConfig.load(LOWDIM, [f"data={dataset_dir}", f"out={tmp_path / 'run'}", "model.rnn_hidden=8",
                                           "data.obs_keys=[joint_pos, ee_pos]", "optim.steps=5", "optim.batch_size=8",
                                           "data.history=2"])  # fmt: skip
        result = train(config, live=url)
        assert rrd_rows(result.recording)["/loss/train"] == 5  # the file gets everything, whatever the viewer does
    finally:
        process.terminate()
        process.wait(timeout=30)


def test_selection_rollouts_choose_the_checkpoint_a_run_acts_with_and_leave_its_training_as_it_was(
    dataset_dir, tmp_path
):
    common = [f"data={dataset_dir}", "data.obs_keys=[joint_pos, ee_pos]", "model.rnn_hidden=8", "optim.steps=4",
              "checkpoint_every=4", "data.val_fraction=0"]  # fmt: skip
    rollout = ["rollout.every=2", "rollout.start=0", "rollout.episodes=2", "rollout.max_steps=5",
               "rollout.task=pick_place_cube"]  # fmt: skip
    plain = train(TrainConfig.load(LOWDIM, [*common, f"out={tmp_path / 'plain'}"]))
    rolled = train(TrainConfig.load(LOWDIM, [*common, f"out={tmp_path / 'rolled'}", *rollout]))
    run = tmp_path / "rolled"
    record = json.loads((run / "selection.json").read_text())
    assert list(record["success_rate"]) == ["step-2", "step-4"], "every due step was checkpointed and rolled out"
    assert record["seed"] == 1000 and record["tasks"] == ["pick_place_cube"]
    assert (run / "best").read_text().strip() == record["best"] == best_of(record["success_rate"])
    assert rolled.selected is not None and rolled.selected.checkpoint == record["best"]
    assert run_checkpoint(run) == run / "checkpoints" / record["best"]
    assert run_checkpoint(tmp_path / "plain") == tmp_path / "plain" / "checkpoints" / "step-4"
    rollouts = run / "checkpoints" / "step-2" / "eval" / "pick_place_cube" / "seed-1000"
    assert len(episodes_in(rollouts)) == 2, "the selection rollouts are recorded like any evaluation"
    assert weights_digest(load_checkpoint(plain.checkpoint).model) == weights_digest(
        load_checkpoint(run / "checkpoints" / "step-4").model
    ), "rolling out between steps changed what the run learned"


def test_the_best_checkpoint_is_the_first_of_those_that_succeed_most():
    assert best_of({"step-1000": 0.5, "step-2000": 0.9, "step-3000": 0.9, "step-4000": 0.7}) == "step-2000"
