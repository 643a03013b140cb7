"""`rovalloc` command line: one subcommand per job, each registered by the module that owns it."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

from service import version

# Each subcommand is registered by the module that owns it, imported only when the parser is
# built: `rovalloc run` builds the parser of `run` alone, so the daemon starts without importing
# the simulator, the demo and the tools (a few hundred ms on the vehicle's computer).
# What `rovalloc --help` lists, in the order a user meets them: run the daemon, set the
# autopilot up for it, check a file, try the allocator, simulate, the demo, metadata for a
# ground station. Each: (name, module, its function that adds the subcommand to the parser).
SUBCOMMANDS: tuple[tuple[str, str, str], ...] = (
    ("run", "service.cli.run", "register"),
    ("setup-autopilot", "service.autopilot.setup_cli", "register"),
    ("check-config", "service.cli.check", "register"),
    ("allocate", "service.cli.tools", "register_allocate"),
    ("envelope", "service.cli.tools", "register_envelope"),
    ("sim", "simulator.cli", "register"),
    ("demo", "demo.run", "register"),
    ("param-metadata", "service.params.metadata", "register"),
    ("web", "service.web.cli", "register"),
)
_NAMES = frozenset(name for name, _, _ in SUBCOMMANDS)


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered (or only the one named `only`)."""
    parser = argparse.ArgumentParser(
        prog="rovalloc",
        description="Thrust allocation for multi-thruster underwater vehicles: a daemon between "
        "the ground station and the autopilot, and the tools around it.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}",
                        help="print the version and exit")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module, register in SUBCOMMANDS:
        if only is None or only == name:
            add: Callable[[Any], None] = getattr(importlib.import_module(module), register)
            add(subparsers)
    return parser


def _quiet_broken_pipe() -> None:
    # The reader (`rovalloc ... | head -1`) went away: not an error of ours. Point stdout at
    # /dev/null so that the interpreter's final flush does not raise a second time.
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `rovalloc` console script; returns the process exit status."""
    try:
        args_list = list(sys.argv[1:] if argv is None else argv)
        named = args_list[0] if args_list and args_list[0] in _NAMES else None
        parser = build_parser(named)
        try:
            args = parser.parse_args(args_list)
        except SystemExit:
            sys.stdout.flush()  # --help, --version: a closed pipe shows up here
            raise
        status: int = args.func(args)
        sys.stdout.flush()
    except BrokenPipeError:
        _quiet_broken_pipe()
        # 128 + SIGPIPE, what a shell reports for a writer cut off by its reader
        return 141
    return status


if __name__ == "__main__":
    sys.exit(main())
