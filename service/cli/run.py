"""`rovalloc run`: start the thrust-allocation daemon.

Exit status: 0 after a stop signal (SIGTERM, SIGINT, SIGHUP, SIGQUIT: each commands neutral
first, see `service.daemon.stop_signals`), 1 when a task crashed or a link could not be opened
(systemd's Restart=on-failure restarts it), 2 for a bad configuration (one line on stderr
naming the file, the key and the value).
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import sys
from pathlib import Path
from typing import Any

from mavlink_bridge.log_setup import LOG_FORMATS, setup_logging

__all__ = ["register", "run_command"]

_log = logging.getLogger(__name__)
_CLI = "command line"


def register(subparsers: Any) -> None:
    """Add the `run` subcommand to the `rovalloc` parser."""
    p = subparsers.add_parser(
        "run",
        help="run the thrust-allocation daemon",
        description="MANUAL_CONTROL from the ground station in, thruster commands to the "
        "autopilot out. Defaults: gcs udpin:0.0.0.0:14550, autopilot udpout:127.0.0.1:14555.",
    )
    p.add_argument("--config", required=True, type=Path, metavar="FILE", help="daemon YAML")
    p.add_argument("--gcs", metavar="URL", help="ground-station link, e.g. udpin:0.0.0.0:14550")
    p.add_argument("--autopilot", metavar="URL",
                   help="autopilot link, e.g. udpout:127.0.0.1:14555")
    p.add_argument("--output-mode", choices=("script", "rc_override", "servo", "actuator"),
                   help="how thruster commands reach the autopilot (overrides output.mode)")
    p.add_argument(
        "--feasibility",
        choices=("garus", "exact", "none"),
        help="stage-1 mode; applied as a change of ALLOC_FEAS (so it is also persisted)",
    )
    p.add_argument("--param-file", type=Path, metavar="FILE",
                   help="parameter file (JSON), overrides the config")
    p.add_argument("--status-file", type=Path, metavar="FILE",
                   help="status JSON written every second")
    p.add_argument("--log-level", choices=("DEBUG", "INFO", "WARNING", "ERROR"),
                   help="log threshold (overrides log_level)")
    p.add_argument("--log-format", choices=LOG_FORMATS, default="auto",
                   help="text, journal (syslog priority prefixes, for journalctl -p), json "
                   "(one object per line); auto: journal when stderr is the journal, else text")
    p.set_defaults(func=run_command)


def _prepare(args: argparse.Namespace) -> Any:
    """Config, vehicle, signing and registry, with the command-line overrides applied."""
    import dataclasses

    from allocator import load_vehicle
    from mavlink_bridge import SigningConfig, SigningKeyError, load_signing_key
    from service.config.daemon_config import OutputMode, load_service_config, parse_link_url
    from service.params.registry import ParameterRegistry
    from service.params.table import FEASIBILITY_CODES, build_specs, make_validator

    config = load_service_config(args.config)
    links = config.links
    if args.gcs is not None:
        links = dataclasses.replace(links, gcs=parse_link_url(args.gcs, _CLI, "--gcs"))
    if args.autopilot is not None:
        url = parse_link_url(args.autopilot, _CLI, "--autopilot")
        links = dataclasses.replace(links, autopilot=url)
    output = config.output
    if args.output_mode is not None:
        output = dataclasses.replace(output, mode=OutputMode(args.output_mode))
    parameters = config.parameters
    if args.param_file is not None:
        parameters = dataclasses.replace(parameters, file=args.param_file)
    telemetry = config.telemetry
    if args.status_file is not None:
        telemetry = dataclasses.replace(telemetry, status_file=args.status_file)
    config = config.replace(
        links=links,
        output=output,
        parameters=parameters,
        telemetry=telemetry,
        log_level=args.log_level or config.log_level,
    )
    setup_logging(config.log_level, args.log_format)
    vehicle = load_vehicle(config.vehicle_path)

    signing = None
    if config.signing.key_file is not None:
        try:
            key = load_signing_key(config.signing.key_file)
        except SigningKeyError as exc:
            raise _config_error(config.source, "signing.key_file", exc.path, exc.reason) from exc
        signing = SigningConfig(
            key=key,
            link_id=config.signing.link_id,
            sign_outgoing=config.signing.sign_outgoing,
            require_signing=config.signing.require_signing,
        )

    registry = ParameterRegistry(
        build_specs(config, vehicle), config.parameters.file, validator=make_validator(vehicle)
    )
    if args.feasibility is not None:
        code = next(c for c, f in FEASIBILITY_CODES.items() if f.value == args.feasibility)
        result = registry.set("ALLOC_FEAS", code)
        if not result.ok:
            raise _config_error(_CLI, "--feasibility", args.feasibility, str(result.reason))
    # imported last: a refused file is reported before the daemon's modules load (start-up time)
    from service.daemon.daemon import Daemon

    return Daemon(config, vehicle, registry, signing=signing)


def _config_error(path: str, key: str, value: object, reason: str) -> Exception:
    from service.errors import ConfigError

    return ConfigError(path, key, value, reason)


def run_command(args: argparse.Namespace) -> int:
    """Run the daemon until a stop signal; returns the process exit status."""
    from allocator import AllocatorError
    from service.errors import ConfigError, ServiceError

    try:
        daemon = _prepare(args)
    except (ConfigError, AllocatorError, ValueError) as exc:
        # AllocatorError covers VehicleConfigError: "<file>: <key>: <reason>, got <value>"
        sys.stderr.write(f"rovalloc run: {exc}\n")
        return 2
    from service.daemon.stop_signals import ignore_stop_signals

    # from here to the exit a stop signal is either the daemon's (while it runs) or ignored
    ignore_stop_signals()
    try:
        asyncio.run(daemon.run())
    except ServiceError as exc:
        _log.error("%s", exc)
        return 1
    except Exception:
        _log.exception("daemon crashed")
        return 1
    return 0
