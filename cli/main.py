"""The ``reel`` command: thin wiring of roboreel's packages (ARCHITECTURE.md section 1).

A :class:`RoboreelError` is a problem the user can fix, and its message says which thing and how: it is
printed as one line, exit status 2. Any other exception is a bug in roboreel and keeps its traceback.
SIGTERM, SIGINT and SIGHUP ask a command to stop (``cli.stopping``): one that sets ``graceful`` in its
defaults checks ``args.stop`` and exits 0 with its summary; any other unwinds as for Ctrl-C (128 + signal).
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from importlib import metadata

from roboreel.schemas.errors import RoboreelError

from .render import errors
from .stopping import stop_on_signals

#: Each subcommand and the module that defines it, in the order ``reel --help`` lists them. A command line
#: naming one imports only its module: the others pull in MuJoCo, PLACO, polars, rerun... for nothing.
COMMANDS = {
    "log": "log_cmd",
    "ls": "ls_cmd",
    "task": "task_cmd",
    "router": "node_cmd",
    "robot": "node_cmd",
    "policy": "node_cmd",
    "record": "record_cmd",
    "replay": "replay_cmd",
    "record-video": "video_cmd",
    "view": "view_cmd",
    "debug": "debug_cmd",
    "discover": "discover_cmd",
    "train": "train_cmd",
    "eval": "eval_cmd",
    "lifelong": "lifelong_cmd",
    "imitate": "imitate_cmd",
}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand, or only of ``command`` when it names one."""
    parser = argparse.ArgumentParser(
        prog="reel",
        description="roboreel: record demonstrations as typed MCAP episodes, learn from them, replay and inspect them.",
    )
    parser.add_argument("--version", action="version", version=f"roboreel {metadata.version('roboreel')}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    modules = [COMMANDS[command]] if command in COMMANDS else list(dict.fromkeys(COMMANDS.values()))
    for name in modules:
        importlib.import_module(f"{__package__}.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser(argv[0] if argv else None).parse_args(argv)
    try:
        with stop_on_signals(graceful=getattr(args, "graceful", False)) as args.stop:
            return args.run(args)
    except BrokenPipeError:  # output piped into `head` and the like
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except RoboreelError as exc:
        errors.print(f"reel: error: {' '.join(str(exc).split())}", soft_wrap=True, markup=False)
        return 2
    except KeyboardInterrupt as exc:
        sig = getattr(exc, "signal", signal.SIGINT)
        errors.print(f"reel: interrupted ({sig.name})")
        return 128 + sig


if __name__ == "__main__":
    sys.exit(main())
