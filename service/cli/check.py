"""`rovalloc check-config FILE`: check a vehicle, daemon or simulator YAML, starting nothing.

The kind is read from the file (a daemon or simulator config names a `vehicle` file, a
simulator config also has a `body`; a vehicle file has neither) unless `--kind` says it. A
config that names a vehicle is checked with that vehicle. A bad file prints its one-line
diagnosis (file, key path, value) to stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from allocator import AllocatorError, load_vehicle
from allocator.yaml_loading import load_yaml_file

__all__ = ["KINDS", "detect_kind", "register"]

EXIT_CONFIG = 2
KINDS = ("vehicle", "daemon", "sim")


def register(subparsers: Any) -> None:
    """Add the `check-config` subcommand."""
    p = subparsers.add_parser(
        "check-config", help="validate a vehicle, daemon or simulator YAML and describe it",
        description="Validate a configuration file without starting anything: a vehicle "
        "file (prints its effectiveness matrix, thrust bounds and attainable sets), a daemon "
        "config or a simulator config (each with the vehicle file it names). Exit status 0 "
        "valid, 2 invalid (one line: file, key, reason, value).")
    p.add_argument("file", type=Path, metavar="FILE", help="the YAML file to check")
    p.add_argument("--kind", choices=KINDS, default=None,
                   help="what the file is (default: read from its keys)")
    p.set_defaults(func=check_command)


def detect_kind(document: object) -> str:
    """The kind of a parsed configuration document (see the module docstring)."""
    if isinstance(document, dict) and "vehicle" in document:
        return "sim" if "body" in document else "daemon"
    return "vehicle"


def _check(path: Path, kind: str) -> str:
    from service.cli.tools import describe_vehicle

    if kind == "vehicle":
        return describe_vehicle(str(path), load_vehicle(path))
    if kind == "daemon":
        from service.config.daemon_config import load_service_config

        config = load_service_config(path)
        vehicle = load_vehicle(config.vehicle_path)
        return (f"{path}: daemon config: OK; output {config.output.mode.value} at "
                f"{config.output.rate_hz:g} Hz, vehicle '{vehicle.name}' "
                f"({config.vehicle_path}, {vehicle.n_thrusters} thrusters)")
    from simulator.config import load_sim_config

    sim = load_sim_config(path)
    return f"{path}: simulator config: OK; vehicle '{sim.vehicle.name}'"


def check_command(args: argparse.Namespace) -> int:
    """Check one file; returns the exit status."""
    from service.errors import ConfigError
    from simulator.base.errors import SimConfigError

    try:
        kind = args.kind or detect_kind(load_yaml_file(args.file))
        text = _check(args.file, kind)
    except (AllocatorError, ConfigError, SimConfigError) as exc:
        # AllocatorError covers a vehicle file's and an unreadable file's one-line diagnosis
        print(str(exc), file=sys.stderr)
        return EXIT_CONFIG
    print(text)
    return 0
