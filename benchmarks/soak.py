"""Soak: 20 minutes of continuous recording, with a robot node restart and a SIGKILLed recorder midway.

Run ``nice python benchmarks/soak.py`` (20 minutes and a little), ``--minutes M`` for another
length, or ``--quick`` (about a minute and a half, used by a smoke test).

What is measured, and why
-------------------------
A lab records for hours: nothing may grow with time, a node that restarts may cost no more
than its own downtime, and a recorder killed outright may lose at most the second its last
chunk held (ARCHITECTURE.md section 4). Three processes, as a lab runs them: ``reel router``;
``reel robot`` in real time (``--speed 1``) with two cameras (agentview and eye_in_hand,
128 px JPEG) and joint states at 100 Hz; and the recorder, this script with
``--recorder-child``: a ``RecorderNode`` and a ``RecordingSession`` (what ``reel record
--robot-remote`` runs) recording episodes back to back. The scripted expert operates; its plan
takes about 13 s of the 60 s episode, and it holds still for the rest (``PatientExpert``),
so every episode lasts its full 1,200 control steps at 20 Hz (``--quick``: 15 s). Midway
(at 40 % of the run) the robot node is stopped with SIGTERM and started again; the episode
under way goes on with the new node. At 60 % the recorder is SIGKILLed mid-episode, its
``.part`` is turned into an episode by ``reel log recover``, and a new recorder goes on. At
the end the recorder is sent SIGTERM: it closes its episode as ``unknown``.

Reported: episodes, messages, drops and gaps (from each episode's outcome record), late
actions and missed steps (``reel record``'s columns), the RSS of the recorder and robot
processes sampled every 30 s (5 s quick), and the data lost at the SIGKILL (from the kill to
the last message the recovered file kept). Targets: each process's RSS grows <= 10 % from 2
minutes into its life (10 % of the run, quick) to its last sample; the loss at the SIGKILL is
<= 1 s; every episode passes ``reel log check`` (``check_episode``), the recovered one
included, and no ``.part`` is left behind.

The exit code is 0 whatever the results (this is a report) unless something fails. The nodes
are always stopped, even when the soak fails; files go to a scratch directory (``--dir``,
``--keep``).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
from report import pass_mark, proc_status, run_in_scratch, scratch_parser  # noqa: E402

from roboreel.replay.actions import late_actions, missed_steps  # noqa: E402
from roboreel.replay.check import check_episode  # noqa: E402
from roboreel.replay.episode_reader import EpisodeReader  # noqa: E402
from roboreel.replay.index import episodes_in  # noqa: E402
from roboreel.schemas.operator import Decision, Observation  # noqa: E402
from roboreel.schemas.transport import call, open_session  # noqa: E402

TASK = "pick_place_cube"
CAMERAS = "agentview,eye_in_hand"
CONTROL_HZ = 20
REEL = [sys.executable, "-m", "roboreel.cli.main"]
RSS_TARGET = 0.10
LOSS_TARGET_S = 1.0


@dataclass(frozen=True)
class Plan:
    seconds: float  # the whole recording
    episode_s: float  # each episode's length
    sample_s: float  # between RSS samples
    settled_s: float  # a process's RSS is compared from this far into its life

    @property
    def episode_steps(self) -> int:
        return int(self.episode_s * CONTROL_HZ)


def full_plan(minutes: float) -> Plan:
    return Plan(minutes * 60.0, 60.0, 30.0, 120.0)


QUICK = Plan(75.0, 15.0, 5.0, 7.5)


class PatientExpert:
    """The task's scripted expert, then still until the episode has lasted ``steps``: episodes of one length.

    The expert's verdict (success, or failure with its reason) is kept and given at the last step."""

    def __init__(self, expert, steps: int) -> None:
        self.expert, self.steps = expert, steps
        self.name, self.source = expert.name, expert.source
        self._verdict: Decision | None = None

    def begin(self, seed: int, info: dict) -> None:
        self.expert.begin(seed, info)
        self._verdict = None

    def act(self, observation: Observation) -> Decision:
        last = observation.step + 1 >= self.steps
        if self._verdict is None:
            decision = self.expert.act(observation)
            if decision.event in ("success", "failure"):
                self._verdict = decision
            elif not last:
                return decision
            else:  # a robot node restarted midway sets the expert back: its plan may not be done in time
                self._verdict = Decision(event="failure", reason="the expert's plan was not done by the episode's end")
        return Decision(event=self._verdict.event, reason=self._verdict.reason) if last else Decision()  # else hold


def child_main(router: str, out_dir: str, steps: str, seed: str) -> int:
    """The recorder process: episodes back to back until SIGTERM, one JSON line per episode on stdout."""
    from roboreel.cli.stopping import stop_on_signals
    from roboreel.control.experts.operator import ExpertOperator
    from roboreel.recorder.recorder_node import RecorderNode
    from roboreel.recorder.session import RecordingSession, SessionConfig
    from roboreel.schemas.transport import node_session

    with stop_on_signals(graceful=True) as stop:
        session = node_session(None, router)
        recorder = RecorderNode(session, out_dir, ("panda/**", "teleop/**"))
        operator = PatientExpert(ExpertOperator(TASK), int(steps))
        # a restarted robot node takes seconds to come back: the session waits for it (observation_timeout)
        config = SessionConfig(TASK, 10**6, int(seed), max_steps=int(steps) + 10, observation_timeout=60.0)
        recording = RecordingSession(session, recorder, operator, config, stop=stop)
        print(json.dumps({"ready": os.getpid()}), flush=True)
        next_seed = int(seed)
        try:
            while not recording.stopped:
                result = recording.record_episode(next_seed)
                print(json.dumps({"episode": result.path, "outcome": result.outcome, "steps": result.steps,
                                  "reason": result.reason}), flush=True)  # fmt: skip
                next_seed += 1
        finally:
            recording.close()
            recorder.close()
            session.close()
    return 0


@dataclass
class Life:
    """One process of a role (a restart begins another), with its RSS samples (seconds since its start, bytes)."""

    role: str
    proc: subprocess.Popen
    started: float
    rss: list[tuple[float, int]] = field(default_factory=list)

    def sample(self) -> None:
        if self.proc.poll() is None:
            self.rss.append((time.monotonic() - self.started, proc_status(self.proc.pid)["VmRSS"]))

    def growth(self, settled_s: float) -> tuple[int, int, float] | None:
        """(RSS once settled, last RSS, growth); None for a life too short to have settled."""
        settled = [b for t, b in self.rss if t >= settled_s]
        if len(settled) < 2:
            return None
        return settled[0], settled[-1], settled[-1] / settled[0] - 1


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _spawn(directory: Path, name: str, command: list[str]) -> subprocess.Popen:
    # PYTHONFAULTHANDLER: a node that hangs in its stop is sent SIGABRT, and its threads' stacks go to its log
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "OMP_NUM_THREADS": "1", "PYTHONFAULTHANDLER": "1"}
    return subprocess.Popen(command, stdout=(directory / f"{name}.log").open("w"), stderr=subprocess.STDOUT, env=env)


def _wait(ready, what: str, proc: subprocess.Popen, log: Path, timeout: float = 180.0) -> None:
    deadline = time.monotonic() + timeout
    while not ready():
        if proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"{what} did not come up (exit {proc.poll()}):\n{log.read_text()[-3000:]}")
        time.sleep(0.2)


class Soak:
    """The three processes and what happens to them."""

    def __init__(self, plan: Plan, directory: Path) -> None:
        self.plan, self.directory = plan, directory
        self.out = directory / "episodes"
        self.router = f"tcp/127.0.0.1:{_free_port()}"
        self.lives: list[Life] = []
        self.events: list[str] = []
        self.kill_ns = 0
        self.recovered: dict = {}
        self._recorders = 0
        self._seen: dict[str, float] = {}  # .part file -> when this loop first saw it

    def _start(self, role: str, command: list[str]) -> Life:
        count = sum(life.role == role for life in self.lives)
        life = Life(role, _spawn(self.directory, f"{role}-{count}", command), time.monotonic())
        self.lives.append(life)
        return life

    def _log(self, life: Life) -> Path:
        index = [x for x in self.lives if x.role == life.role].index(life)
        return self.directory / f"{life.role}-{index}.log"

    def start_robot(self) -> Life:
        life = self._start("robot", [*REEL, "robot", "--task", TASK, "--speed", "1", "--cameras", CAMERAS,
                                     "--router", self.router])  # fmt: skip
        session = open_session(connect=[self.router])
        try:
            _wait(lambda: self._answers(session), "the robot node", life.proc, self._log(life))
        finally:
            session.close()
        return life

    @staticmethod
    def _answers(session) -> bool:
        try:
            return bool(call(session, "panda/service/info", b"{}", timeout=2))
        except Exception:  # not up yet
            return False

    def start_recorder(self) -> Life:
        seed = 1000 * self._recorders
        self._recorders += 1
        life = self._start("recorder", [sys.executable, __file__, "--recorder-child", self.router, str(self.out),
                                        str(self.plan.episode_steps), str(seed)])  # fmt: skip
        _wait(lambda: '"ready"' in self._log(life).read_text(), "the recorder", life.proc, self._log(life))
        return life

    def stop(self, life: Life, sig: signal.Signals = signal.SIGTERM, timeout: float = 30.0) -> int:
        life.sample()
        life.proc.send_signal(sig)
        try:
            return life.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.events.append(f"{life.role} (pid {life.proc.pid}) still running {timeout:g} s after {sig.name}: "
                               f"aborted, its stacks are in {self._log(life).name}")  # fmt: skip
            life.proc.send_signal(signal.SIGABRT)
            try:
                return life.proc.wait(10)
            except subprocess.TimeoutExpired:
                life.proc.kill()
                return life.proc.wait(10)

    def run(self, console: Console) -> None:
        router = self._start("router", [*REEL, "router", "--listen", self.router])
        try:
            _wait(lambda: _connects(self.router), "the router", router.proc, self._log(router))
            robot, recorder = self.start_robot(), self.start_recorder()
            began = time.monotonic()
            next_sample, restarted, killed = began, False, False
            console.print(f"recording {self.plan.seconds / 60:g} min into {self.out}", highlight=False)
            while (now := time.monotonic()) - began < self.plan.seconds:
                mid_episode = self._mid_episode()
                if now >= next_sample:
                    for life in (robot, recorder):
                        life.sample()
                    next_sample += self.plan.sample_s
                if not restarted and now - began >= 0.4 * self.plan.seconds and mid_episode:
                    code = self.stop(robot)
                    self.events.append(f"{now - began:.0f} s: robot node stopped (SIGTERM, exit {code}), restarted")
                    robot, restarted = self.start_robot(), True
                if not killed and now - began >= 0.6 * self.plan.seconds and mid_episode:
                    (part,) = self.out.glob("*.mcap.part")
                    self.kill_ns = time.time_ns()
                    self.stop(recorder, signal.SIGKILL)
                    self.recovered = self._recover(part)
                    self.events.append(f"{now - began:.0f} s: recorder SIGKILLed mid-episode, {part.name} recovered")
                    recorder, killed = self.start_recorder(), True
                time.sleep(0.2)
            code = self.stop(recorder)
            self.events.append(f"{time.monotonic() - began:.0f} s: recorder stopped (SIGTERM, exit {code})")
        finally:
            for life in self.lives:
                if life.proc.poll() is None:
                    self.stop(life)

    def _mid_episode(self) -> bool:
        """Whether the episode being written began a few seconds ago and has a few to go: its reset and info
        calls are answered (a robot node stopped while a service call waits does not answer it, and its stop
        waits for the call's timeout), and the recorder is writing, not closing. Episodes begin when their
        ``.part`` file appears (this loop looks every 0.2 s)."""
        now = time.monotonic()
        parts = {p.name for p in self.out.glob("*.mcap.part")}
        self._seen = {name: self._seen.get(name, now) for name in parts}
        return any(2.0 <= now - first <= self.plan.episode_s - 3.0 for first in self._seen.values())

    def _recover(self, part: Path) -> dict:
        done = subprocess.run([*REEL, "log", "recover", str(part), "--json"], capture_output=True, text=True,
                              timeout=300)  # fmt: skip
        if done.returncode != 0:
            raise RuntimeError(f"reel log recover {part} failed:\n{done.stdout}{done.stderr}")
        report = json.loads(done.stdout)
        output = Path(report["output"])
        if check_episode(output) == []:  # as its message says: the original goes once the output is checked
            part.unlink()
        with EpisodeReader(output) as reader:
            last = max(t.end_ns for t in reader.topics())
        report["lost_s"] = (self.kill_ns - last) / 1e9
        return report


def _connects(endpoint: str) -> bool:
    host, port = endpoint.removeprefix("tcp/").rsplit(":", 1)
    try:
        socket.create_connection((host, int(port)), timeout=1).close()
        return True
    except OSError:
        return False


@dataclass
class EpisodeRow:
    name: str
    outcome: str
    seconds: float
    messages: int
    dropped: int
    gaps: int
    late: str
    missed: int
    problems: int


def episode_rows(out: Path) -> list[EpisodeRow]:
    rows = []
    for path in sorted(episodes_in(out), key=lambda p: p.stat().st_mtime):
        with EpisodeReader(path) as reader:
            topics = reader.topics()
            outcome = reader.metadata.outcome
            closed = any(t.topic == "episode/outcome" for t in topics)  # a recovered episode has no outcome record
            record = next(reader.messages(["episode/outcome"])).message if closed else None
        late, actions = late_actions(path, "panda/action")
        span = (max(t.end_ns for t in topics) - min(t.start_ns for t in topics)) / 1e9
        rows.append(EpisodeRow(
            path.name, outcome, span, sum(t.count for t in topics),
            sum(record.dropped.values()) if record else 0, sum(record.gaps.values()) if record else 0,
            f"{late}/{actions}", missed_steps(path, "panda"), len(check_episode(path)),
        ))  # fmt: skip
    return rows


def report(soak: Soak, console: Console) -> None:
    rows = episode_rows(soak.out)
    columns = ["episode", "outcome", "s", "messages", "dropped", "gaps", "late actions", "missed steps", "problems"]
    table = Table(title="episodes", title_justify="left")
    for name in columns:
        table.add_column(name, justify="left" if name in ("episode", "outcome") else "right")
    for r in rows:
        table.add_row(r.name, r.outcome, f"{r.seconds:.1f}", f"{r.messages:,}", str(r.dropped), str(r.gaps), r.late,
                      str(r.missed), str(r.problems))  # fmt: skip
    console.print(table)
    for event in soak.events:
        console.print(event, highlight=False)
    rss = Table(title=f"RSS, MiB (sampled every {soak.plan.sample_s:g} s)", title_justify="left")
    for name in ("process", "samples", f"at {soak.plan.settled_s:g} s", "last", "growth"):
        rss.add_column(name, justify="left" if name == "process" else "right")
    growths = []
    for life in (x for x in soak.lives if x.role != "router"):
        g = life.growth(soak.plan.settled_s)
        if g is not None:
            growths.append((life.role, g[2]))
        cells = ("-", "-", "too short") if g is None else (f"{g[0] / 2**20:.1f}", f"{g[1] / 2**20:.1f}", f"{g[2]:+.1%}")
        rss.add_row(f"{life.role} (pid {life.proc.pid})", str(len(life.rss)), *cells)
    console.print(rss)
    for life in (x for x in soak.lives if x.role != "router"):
        timeline = " ".join(f"{t:.0f}s:{b / 2**20:.0f}" for t, b in life.rss)
        console.print(f"{life.role} (pid {life.proc.pid}) RSS MiB by age: {timeline}", highlight=False)
    late_steps = [_summary_cell(soak._log(life), "late steps") for life in soak.lives if life.role == "robot"]
    console.print("robot late steps (control periods behind real time), per robot process: "
                  + ", ".join("-" if n is None else str(n) for n in late_steps), highlight=False)  # fmt: skip
    messages = sum(r.messages for r in rows)
    dropped, gaps = sum(r.dropped for r in rows), sum(r.gaps for r in rows)
    late = [tuple(map(int, r.late.split("/"))) for r in rows]
    console.print(f"episodes {len(rows)}, messages {messages:,}, dropped {dropped}, gaps {gaps}, late actions "
                  f"{sum(a for a, _ in late)} of {sum(b for _, b in late)}, missed steps "
                  f"{sum(r.missed for r in rows)}", highlight=False)  # fmt: skip
    for role in ("recorder", "robot"):
        worst = max((g for r, g in growths if r == role), default=None)
        if worst is None:
            console.print(f"{role} RSS growth: no process lived past {soak.plan.settled_s:g} s", highlight=False)
        else:
            console.print(f"{role} RSS growth from {soak.plan.settled_s:g} s into its life {worst:+.1%} <= "
                          f"{RSS_TARGET:.0%}: {pass_mark(worst <= RSS_TARGET)}", highlight=False)  # fmt: skip
    if soak.recovered:
        lost = soak.recovered["lost_s"]
        exact = "" if soak.recovered["lost_messages_exact"] else "about "
        console.print(f"recover kept {soak.recovered['kept_messages']:,} messages, {exact}"
                      f"{soak.recovered['lost_messages']:,} lost", highlight=False)  # fmt: skip
        console.print(f"data lost at the SIGKILL {lost:.2f} s <= {LOSS_TARGET_S:g} s: "
                      f"{pass_mark(0 <= lost <= LOSS_TARGET_S)}", highlight=False)  # fmt: skip
    else:
        console.print(f"data lost at the SIGKILL: no SIGKILL happened: {pass_mark(False)}", highlight=False)
    bad = [r.name for r in rows if r.problems]
    parts = list(soak.out.glob("*.part"))
    console.print(f"episodes passing reel log check {len(rows) - len(bad)} of {len(rows)}, .part files left "
                  f"{len(parts)}: {pass_mark(not bad and not parts and len(rows) > 0)}", highlight=False)  # fmt: skip


def _summary_cell(log: Path, column: str) -> str | None:
    """A column of the summary table a node printed when it stopped (None if it printed none)."""
    lines = log.read_text().splitlines()
    for i, line in enumerate(lines):
        header = [c.strip() for c in line.split("┃")]
        if column in header:
            values = next((x for x in lines[i + 1 :] if "│" in x), "").split("│")
            return values[header.index(column)].strip() if len(values) == len(header) else None
    return None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--recorder-child"]:
        return child_main(*argv[1:5])
    parser = scratch_parser(__doc__, "a 75 s soak with 15 s episodes (a smoke test, not a measurement)")
    parser.add_argument("--minutes", type=float, default=20.0, help="length of the recording (default 20)")
    args = parser.parse_args(argv)
    if args.minutes <= 0:
        parser.error("--minutes must be positive")
    plan = QUICK if args.quick else full_plan(args.minutes)

    def run(directory: Path, console: Console) -> None:
        soak = Soak(plan, directory)
        soak.run(console)
        report(soak, console)

    return run_in_scratch(run, "roboreel-soak-", args.dir, args.keep)


if __name__ == "__main__":
    sys.exit(main())
