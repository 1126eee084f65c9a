"""The Zenoh options of every command that starts a node: light, so that `reel view --live` loads no simulator."""

from __future__ import annotations

import argparse

from roboreel.schemas.transport import DEFAULT_ROUTER


def add_zenoh_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--router",
        default=DEFAULT_ROUTER,
        help=f"the router a node started on its own connects to (default {DEFAULT_ROUTER}, started by `reel router`)",
    )
    parser.add_argument(
        "--zenoh-config",
        metavar="FILE",
        help="a Zenoh JSON5 config used as is instead of the loopback default (networks, TLS, access control)",
    )
