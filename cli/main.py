"""The ``reel`` command: thin wiring of roboreel's packages (DESIGN.md section 1)."""

from __future__ import annotations

import argparse
import os
import sys
from importlib import metadata

from . import log_cmd, ls_cmd, node_cmd, record_cmd, replay_cmd, task_cmd, video_cmd, view_cmd
from .render import errors

# Errors a user can act on: print the message, no traceback.
_USER_ERRORS = (OSError, ValueError, KeyError)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="reel",
        description="roboreel: record demonstrations as typed MCAP episodes, learn from them, replay and inspect them.",
    )
    parser.add_argument("--version", action="version", version=f"roboreel {metadata.version('roboreel')}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    log_cmd.add_parser(sub)
    ls_cmd.add_parser(sub)
    task_cmd.add_parser(sub)
    node_cmd.add_parser(sub)
    record_cmd.add_parser(sub)
    replay_cmd.add_parser(sub)
    video_cmd.add_parser(sub)
    view_cmd.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except BrokenPipeError:  # output piped into `head` and the like
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except _USER_ERRORS as exc:
        errors.print(f"reel: error: {exc}", soft_wrap=True)
        return 2
    except KeyboardInterrupt:
        errors.print("reel: interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
