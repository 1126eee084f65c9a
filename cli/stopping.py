"""Stopping on a signal: SIGTERM, SIGINT and SIGHUP ask a command to stop; a second one exits at once.

systemd, ``docker stop``, Slurm and Kubernetes stop a process with SIGTERM, a terminal with
SIGINT (Ctrl-C) or SIGHUP (its window closed): each is a request to stop, not a kill. A
command that stops gracefully (``reel record``, ``robot``, ``router``, ``replay``,
``policy``, ``view --serve``, ``train``, ``eval``) is handed a :class:`StopRequest` as
``args.stop`` and checks it where it can stop cleanly: between control steps, training
steps, rollouts or messages; it then closes what it has open (an episode as ``unknown``, a
checkpoint), prints its summary and exits 0. A second signal while it does so exits at
once, with 128 + the signal's number, as an unhandled signal would.

Every other command (they finish in moments) turns the signal into :class:`_Interrupted`, a
``KeyboardInterrupt``, so its ``finally`` clauses run as they do for Ctrl-C.

The signal is read on a thread of its own, from the wake-up file descriptor Python's C-level
handler writes to (``signal.set_wakeup_fd``), so setting the event never runs inside a
Python signal handler, where taking the event's lock could deadlock the thread it interrupted, and a
second signal exits even while the main thread is inside a long call into C. A process forked from
here (a DataLoader worker) gets the default handlers back: its signals are not this command's.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

#: The signals that ask for a stop.
SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)


class StopRequest(threading.Event):
    """Set once a stop was asked for; ``reason`` says by what ("stopped by SIGTERM")."""

    def __init__(self) -> None:
        super().__init__()
        self.reason = ""
        self.signal: signal.Signals | None = None

    def request(self, sig: signal.Signals) -> None:
        self.signal, self.reason = sig, f"stopped by {sig.name}"
        self.set()


class _Interrupted(KeyboardInterrupt):
    """A signal that stops a command with no graceful stop of its own: it unwinds as Ctrl-C does."""

    def __init__(self, sig: signal.Signals) -> None:
        super().__init__(f"stopped by {sig.name}")
        self.signal = sig


@contextmanager
def stop_on_signals(*, graceful: bool) -> Iterator[StopRequest]:
    """Within the block, the :data:`SIGNALS` set the :class:`StopRequest` yielded (``graceful``) or raise
    :class:`_Interrupted` in the main thread (not ``graceful``). Off the main thread signals cannot be
    handled, and the request is never set."""
    stop = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    if not graceful:
        previous = {sig: signal.signal(sig, _interrupt) for sig in SIGNALS}
        try:
            yield stop
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        return
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    previous = {sig: signal.signal(sig, _noted) for sig in SIGNALS}
    previous_fd = signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    _installed.append((previous, previous_fd))
    watcher = threading.Thread(target=_watch, args=(read_fd, stop), name="stop-signals", daemon=True)
    watcher.start()
    try:
        yield stop
    finally:
        _restore()
        os.close(write_fd)  # the watcher reads end-of-file and closes its end
        watcher.join(1.0)


#: What ``stop_on_signals`` replaced (handlers, wake-up fd) while it is active.
_installed: list[tuple[dict, int]] = []


def _restore() -> None:
    """Put back the handlers and wake-up fd ``stop_on_signals`` replaced (also in a forked child)."""
    if _installed:
        previous, previous_fd = _installed.pop()
        signal.set_wakeup_fd(previous_fd)
        for sig, handler in previous.items():
            signal.signal(sig, handler)


os.register_at_fork(after_in_child=_restore)


def _interrupt(signum: int, _frame: object) -> None:
    raise _Interrupted(signal.Signals(signum))


def _noted(_signum: int, _frame: object) -> None:
    """The Python-level handler: none is needed (the watcher acts), but one must be set for the wake-up fd."""


def _watch(read_fd: int, stop: StopRequest) -> None:
    ours = {int(sig) for sig in SIGNALS}
    try:
        while data := os.read(read_fd, 64):
            for signum in (b for b in data if b in ours):
                sig = signal.Signals(signum)
                if stop.is_set():
                    os.write(2, f"reel: {sig.name} again: exiting now\n".encode())
                    os._exit(128 + signum)
                os.write(2, f"reel: {sig.name}: stopping ({sig.name} again exits at once)\n".encode())
                stop.request(sig)
    finally:
        os.close(read_fd)
