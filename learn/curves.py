"""Training curves, as a stage rerun shows: ``train.rrd`` on a ``step`` timeline, ``loss.csv``, and ``loss.png``.

Every step logs the training loss (and any further loss terms an algorithm returns), the
learning rate and the gradient norm before clipping; every ``log_every`` steps, the
validation loss too, and a row of ``loss.csv``. The recording goes to the run folder and,
with ``live`` (a gRPC URL: ``spawn_viewer``, ``serve_web``), to a viewer as it trains. A
resumed run writes ``train-from-<step>.rrd`` beside the first file, under the same
recording id, so ``rerun RUN/*.rrd`` shows one curve. The PNG is drawn from the CSV with
matplotlib at the end: loss, gradient norm and learning rate over steps, with axes, a
legend, and a logarithmic step axis once the run spans two decades of steps.
"""

from __future__ import annotations

import csv
import socket
import subprocess
import sys
import time
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

#: The columns of ``loss.csv``, one row every ``log_every`` steps.
COLUMNS = ("step", "train_loss", "val_loss", "lr", "grad_norm")

#: The port a spawned native viewer listens on (rerun's default).
VIEWER_PORT = 9876


class TrainingLog:
    def __init__(self, out: Path, *, start_step: int = 0, live: str | None = None) -> None:
        self.csv = out / "loss.csv"
        _prepare_csv(self.csv, fresh=start_step == 0)
        self.rrd = out / ("train.rrd" if start_step == 0 else f"train-from-{start_step}.rrd")
        self.rec = rr.RecordingStream("roboreel-train", recording_id=f"train-{out.resolve().name}")
        self.rec.set_sinks(rr.FileSink(str(self.rrd)), *([rr.GrpcSink(live)] if live else []))
        self.rec.send_blueprint(
            rrb.Blueprint(
                rrb.Vertical(
                    rrb.TimeSeriesView(origin="loss", name="loss"),
                    rrb.Horizontal(
                        rrb.TimeSeriesView(origin="rollout", name="success rate (selection rollouts)"),
                        rrb.TimeSeriesView(origin="optim/lr", name="learning rate"),
                        rrb.TimeSeriesView(origin="optim/grad_norm", name="gradient norm"),
                    ),
                    row_shares=[2, 1],
                ),
                collapse_panels=True,
            )
        )

    def step(self, step: int, losses: dict[str, float], lr: float, grad_norm: float) -> None:
        """One optimizer step: ``losses["loss"]`` is what was minimised, the other terms what it is made of."""
        self.rec.set_time("step", sequence=step)
        for name, value in losses.items():
            self.rec.log("loss/train" if name == "loss" else f"loss/train_{name}", rr.Scalars(value))
        self.rec.log("optim/lr", rr.Scalars(lr))
        self.rec.log("optim/grad_norm", rr.Scalars(grad_norm))

    def row(self, step: int, loss: float, val: float | None, lr: float, grad_norm: float) -> None:
        """The ``log_every`` row: the validation loss joins the recording, and the row the CSV."""
        if val is not None:
            self.rec.set_time("step", sequence=step)
            self.rec.log("loss/val", rr.Scalars(val))
        with open(self.csv, "a", newline="") as f:
            csv.writer(f).writerow([step, f"{loss:.6g}", "" if val is None else f"{val:.6g}", f"{lr:.6g}",
                                    f"{grad_norm:.6g}"])  # fmt: skip

    def success(self, step: int, rate: float) -> None:
        """A checkpoint's success rate in the selection rollouts (``learn.selection``)."""
        self.rec.set_time("step", sequence=step)
        self.rec.log("rollout/success_rate", rr.Scalars(rate))

    def close(self, png: Path | None = None) -> list[str]:
        """Flush the recording; draw ``png`` from the CSV (the curves drawn, by label)."""
        self.rec.flush()
        return plot_curves(self.csv, png) if png is not None else []


def _prepare_csv(path: Path, *, fresh: bool) -> None:
    """A new CSV with the header, or the old one kept (a run from before lr and grad_norm were columns gains them,
    empty for its earlier rows)."""
    if fresh or not path.exists():
        path.write_text(",".join(COLUMNS) + "\n")
        return
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if rows and tuple(rows[0]) != COLUMNS:
        with open(path, "w", newline="") as f:
            writer = csv.DictWriter(f, COLUMNS, restval="", extrasaction="ignore")
            writer.writeheader()
            writer.writerows(rows)


def plot_curves(csv_path: Path, png: Path) -> list[str]:
    """``png``: loss (train and validation), gradient norm and learning rate against steps; the labels drawn."""
    from matplotlib.figure import Figure  # Agg, no pyplot: nothing global, no display needed

    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return []

    def column(name: str) -> tuple[list[float], list[float]]:
        kept = [(float(r["step"]), float(r[name])) for r in rows if r.get(name)]
        return [s for s, _ in kept], [v for _, v in kept]

    figure = Figure(figsize=(8, 7), layout="constrained")
    loss, grad, lr = figure.subplots(3, 1, sharex=True, height_ratios=[2, 1, 1])
    drawn = []
    for axes, name, label, colour in ((loss, "train_loss", "train", "tab:orange"),
                                      (loss, "val_loss", "validation", "tab:blue"),
                                      (grad, "grad_norm", "gradient norm (before clipping)", "tab:green"),
                                      (lr, "lr", "learning rate", "tab:purple")):  # fmt: skip
        steps, values = column(name)
        if steps:
            axes.plot(steps, values, label=label, color=colour, marker="." if len(steps) < 20 else None)
            drawn.append(label)
    loss.set_ylabel("loss")
    grad.set_ylabel("gradient norm")
    lr.set_ylabel("learning rate")
    lr.set_xlabel("step")
    steps = [float(r["step"]) for r in rows]
    if min(steps) > 0 and max(steps) / min(steps) >= 100:
        lr.set_xscale("log")  # the early fall of the loss is most of the story; shared by all three
    for axes in (loss, grad, lr):
        axes.grid(True, alpha=0.3)
        if axes.get_legend_handles_labels()[0]:
            axes.legend(loc="upper right")
    figure.suptitle(f"{csv_path.parent.name}: {len(rows)} logged steps, last {int(steps[-1])}")
    figure.savefig(png, dpi=100)
    return drawn


def spawn_viewer() -> str:
    """A native rerun viewer on this machine (the one already running, if any); the URL to stream to."""
    rr.spawn(port=VIEWER_PORT, connect=False)
    return f"rerun+http://127.0.0.1:{VIEWER_PORT}/proxy"


def serve_web() -> tuple[subprocess.Popen, str, str]:
    """rerun's web viewer and gRPC proxy, bound to 127.0.0.1 only (reach it over SSH with ``-L``): the process,
    the URL to stream to and the page to open. rerun's CLI is used because the SDK's servers take no bind address
    and listen on every interface."""
    grpc, web = _free_port(), _free_port()
    command = [sys.executable, "-m", "rerun_cli", "--serve-web", "--bind", "127.0.0.1", "--port", str(grpc),
               "--web-viewer-port", str(web)]  # fmt: skip
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 30
    while True:
        try:
            socket.create_connection(("127.0.0.1", grpc), timeout=1).close()
            break
        except OSError:
            if process.poll() is not None or time.monotonic() > deadline:
                process.kill()
                raise OSError(f"rerun's web viewer did not start listening on 127.0.0.1:{grpc}") from None
            time.sleep(0.1)
    url = f"rerun+http://127.0.0.1:{grpc}/proxy"
    return process, url, f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
