"""Robot loop benchmark: lock-step over Zenoh against the in-process loop, and a policy node's round trip.

Run ``python benchmarks/loop.py`` (a few minutes on a 2-core machine) or
``python benchmarks/loop.py --quick`` (about a minute, used by a smoke test).

What is measured, and why
-------------------------
Every run of the simulated robot goes through one stepping core (``control.loop.RobotLoop``).
Recording, evaluation and ``reel policy`` run it as a robot node in lock-step with a
commander: the node publishes an observation and steps once the answer has arrived. That
handshake must not cost much of what the loop itself costs, and a policy node must answer
quickly enough for 20 Hz control. Each number is measured in this run:

* **Lock-step over Zenoh vs the in-process loop, steps/s.** The baseline is the stepping core
  driven directly in this process by the zero policy (``ConstantPolicy``: hold still, gripper
  open), every message of every period serialized as it would be for the wire, on
  ``pick_place_cube`` without cameras. Against it: ``reel router``, ``reel robot --speed 0``
  and ``reel policy zero`` as three processes, the robot in lock-step with the policy node;
  steps/s is read from the robot's own step counter over a window. Target: >= 0.5x. The
  same handshake on one in-process session (what ``reel eval`` runs) is printed as well.
* **Round trip of the low-dim BC-RNN policy node**, p50 and p99 in milliseconds: from the
  robot publishing an observation to it receiving the answer, measured by the robot node
  itself, with ``reel policy RUN`` answering for a checkpoint of the shipped recipe,
  ``learn/configs/bc_rnn_lowdim.yaml`` (one 256-unit LSTM over a history of 10: what
  ``make demo`` and ``reel train`` give a user; it is trained only a few steps here, as acting
  costs the same whatever the weights). Target: p99 <= 5 ms. The same for robomimic's size,
  ``bc_rnn_lowdim_robomimic.yaml`` (2 x 400), is printed beside it without a verdict: on two
  shared cores its per-step products, done while the robot steps, compete with the robot for
  them. The robot's missed steps in the measured windows must be 0.
* The in-process baseline is measured before and after the runs over Zenoh, and the faster
  of the two is the one judged against: this machine's speed drifts within a run.

The exit code is 0 whatever the results (this is a report) unless something fails.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from rich.console import Console

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
from report import pass_mark, run_in_scratch, scratch_parser  # noqa: E402

from roboreel.control.env import PandaEnv  # noqa: E402
from roboreel.control.loop import RobotLoop  # noqa: E402
from roboreel.control.policy import ConstantPolicy  # noqa: E402
from roboreel.control.policy_node import PolicyNode  # noqa: E402
from roboreel.control.robot_node import RobotNode, RobotNodeConfig  # noqa: E402
from roboreel.control.tasks.registry import get_task  # noqa: E402
from roboreel.schemas.transport import call, open_session  # noqa: E402

TASK = "pick_place_cube"
REEL = [sys.executable, "-m", "roboreel.cli.main"]
SPEED_TARGET = 0.5
P99_TARGET_MS = 5.0
SHIPPED, ROBOMIMIC = "bc_rnn_lowdim", "bc_rnn_lowdim_robomimic"  # learn/configs: the one judged, the one shown


def in_process_loop(steps: int) -> float:
    """Steps/s of the stepping core driven directly by the zero policy, every message serialized."""
    env = PandaEnv(get_task(TASK))
    loop = RobotLoop(env, lambda topic, message: message.SerializeToString())
    policy = ConstantPolicy()
    latest: dict = {}
    loop.reset(0)
    began = time.perf_counter()
    for _ in range(steps):
        loop.step(policy.act(latest).command)
    elapsed = time.perf_counter() - began
    env.close()
    return steps / elapsed


def in_process_lockstep(seconds: float) -> float:
    """Steps/s of a robot node and a policy node on one in-process session (what ``reel eval`` runs)."""
    session = open_session()
    robot = RobotNode(session, RobotNodeConfig(task=TASK, speed=0.0))
    stop = threading.Event()
    thread = threading.Thread(target=robot.run, args=(stop,), daemon=True)
    thread.start()
    node = PolicyNode(session, ConstantPolicy())
    try:
        time.sleep(1.0)  # the commander attaches, the first steps run
        first, began = robot.stats.control_steps, time.perf_counter()
        time.sleep(seconds)
        return (robot.stats.control_steps - first) / (time.perf_counter() - began)
    finally:
        node.close()
        stop.set()
        thread.join(10)
        robot.close()
        session.close()


def _spawn(directory: Path, name: str, *args: str) -> subprocess.Popen:
    log = (directory / f"{name}.log").open("w")
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "OMP_NUM_THREADS": "1"}
    return subprocess.Popen([*REEL, *args], stdout=log, stderr=subprocess.STDOUT, env=env)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(procs: list[subprocess.Popen]) -> None:
    for proc in reversed(procs):
        if proc.poll() is None:
            proc.terminate()
            proc.wait(10)


def over_zenoh(directory: Path, router: str, policy: str, seconds: float) -> dict:
    """Robot and policy node as two processes through ``router``: the robot's steps/s, round trip, missed steps."""
    procs = [_spawn(directory, "robot", "robot", "--task", TASK, "--speed", "0", "--router", router)]
    try:
        session = open_session(connect=[router])
        try:
            info = lambda: json.loads(call(session, "panda/service/info", b"{}", timeout=120))  # noqa: E731
            info()  # the robot is up
            procs.append(_spawn(directory, "policy", "policy", policy, "--router", router))
            deadline = time.monotonic() + 180
            while (state := info())["commanders"] < 1 or state["answer_latency_ms"]["count"] < 20:
                if time.monotonic() > deadline:
                    _stop(procs)  # their summaries say what they saw
                    logs = "\n".join(f"{p.name}:\n{p.read_text()}" for p in sorted(directory.glob("*.log")))
                    raise RuntimeError(f"the policy node did not attach; the robot's info: {json.dumps(state)}\n{logs}")
                time.sleep(0.2)
            first, began = info(), time.perf_counter()
            time.sleep(seconds)
            last = info()
            steps_per_s = (last["control_steps"] - first["control_steps"]) / (time.perf_counter() - began)
            # in the measured window: joining a free-running robot midway, a commander may miss the step it joined in
            missed = last["missed_steps"] - first["missed_steps"]
        finally:
            session.close()
    finally:
        _stop(procs)
    return {"steps_per_s": steps_per_s, "latency": last["answer_latency_ms"], "missed": missed}


def record_demos(directory: Path, demos: int) -> Path:
    out = directory / "demos"
    subprocess.run([*REEL, "record", "--task", TASK, "--device", "scripted", "--episodes", str(demos), "--out",
                    str(out)], check=True, capture_output=True)  # fmt: skip
    return out


def train_bc_rnn(directory: Path, demos: Path, recipe: str, steps: int) -> Path:
    """A checkpoint of the low-dim BC-RNN ``recipe`` (a config of ``learn/configs``), trained ``steps`` steps."""
    run = directory / recipe
    config = ROOT.parent / "learn" / "configs" / f"{recipe}.yaml"
    subprocess.run([*REEL, "train", "--config", str(config), "--set", f"data={demos}", "--set", f"out={run}",
                    "--set", f"optim.steps={steps}", "--set", "data.val_fraction=0"], check=True,
                   capture_output=True)  # fmt: skip
    return run


def main() -> int:
    parser = scratch_parser(__doc__, "fewer steps and shorter windows (a smoke test, not a measurement)")
    args = parser.parse_args()
    steps, seconds = (300, 2.0) if args.quick else (2000, 10.0)

    def run(directory: Path, console: Console) -> None:
        before = in_process_loop(steps)
        local = in_process_lockstep(seconds)
        demos = record_demos(directory, demos=1 if args.quick else 2)
        checkpoints = {recipe: train_bc_rnn(directory, demos, recipe, steps=2 if args.quick else 50)
                       for recipe in (SHIPPED, ROBOMIMIC)}  # fmt: skip
        router = f"tcp/127.0.0.1:{_free_port()}"
        proc = _spawn(directory, "router", "router", "--listen", router)
        try:
            time.sleep(1.0)
            zero = over_zenoh(directory, router, "zero", seconds)
            bc_rnn = {recipe: over_zenoh(directory, router, str(run), seconds) for recipe, run in checkpoints.items()}
        finally:
            proc.terminate()
            proc.wait(10)
        after = in_process_loop(steps)
        baseline = max(before, after)
        ratio = zero["steps_per_s"] / baseline
        console.print(f"in-process loop (zero policy, messages serialized): {before:.0f} steps/s before, "
                      f"{after:.0f} after")  # fmt: skip
        console.print(f"lock-step, one in-process session (reel eval): {local:.0f} steps/s ({local / before:.2f}x)")
        z = zero["latency"]
        console.print(f"lock-step over Zenoh, 3 processes (zero policy): {zero['steps_per_s']:.0f} steps/s, "
                      f"round trip p50 {z['p50']:.2f} ms p99 {z['p99']:.2f} ms")  # fmt: skip
        console.print(f"lock-step over Zenoh vs in-process loop (the faster of the two): {ratio:.2f}x "
                      f"(target >= {SPEED_TARGET}x): {pass_mark(ratio >= SPEED_TARGET)}")  # fmt: skip
        for recipe, result in bc_rnn.items():
            latency, rate = result["latency"], result["steps_per_s"]
            console.print(f"BC-RNN policy node round trip, {recipe}: p50 {latency['p50']:.2f} ms, p99 "
                          f"{latency['p99']:.2f} ms over {latency['count']} steps ({rate:.0f} steps/s)")  # fmt: skip
        p99 = bc_rnn[SHIPPED]["latency"]["p99"]
        console.print(f"BC-RNN round trip p99 <= {P99_TARGET_MS:g} ms (the shipped recipe, {SHIPPED}): "
                      f"{pass_mark(p99 <= P99_TARGET_MS)}")  # fmt: skip
        missed = zero["missed"] + sum(result["missed"] for result in bc_rnn.values())
        console.print(f"missed steps over Zenoh = 0: {pass_mark(missed == 0)}")

    return run_in_scratch(run, "roboreel-loop-", args.dir, args.keep)


if __name__ == "__main__":
    sys.exit(main())
