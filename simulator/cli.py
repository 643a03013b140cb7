"""``rovalloc sim`` / ``python -m simulator``: run the loopback vehicle until interrupted."""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import logging
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from types import MappingProxyType

from mavlink_bridge import BridgeError
from mavlink_bridge.log_setup import LOG_FORMATS, setup_logging
from simulator.ardusub import RcReceiver
from simulator.autopilot import AutopilotOptions, SimAutopilot
from simulator.base.errors import SimConfigError
from simulator.base.params import ParamError, parse_param_assignment
from simulator.config import check_rates, load_sim_config
from simulator.telemetry import Flavour

__all__ = ["add_arguments", "build_parser", "main", "register", "run_sim"]

_log = logging.getLogger(__name__)

DEFAULT_LISTEN = "udpin:127.0.0.1:14560"
_DESCRIPTION = ("Run the loopback vehicle: a simulated BlueROV2 behind a fake ArduSub or PX4 "
                "autopilot that speaks MAVLink on --listen, until SIGINT or SIGTERM.")


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0.0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def _assignment(text: str) -> tuple[str, float]:
    try:
        return parse_param_assignment(text)
    except ParamError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of the simulator, shared by ``rovalloc sim`` and ``python -m simulator``."""
    parser.add_argument("--sim-config", required=True, metavar="FILE",
                        help="simulator YAML, e.g. config/sim_bluerov2.yaml")
    parser.add_argument("--listen", default=DEFAULT_LISTEN, metavar="URL",
                        help=f"MAVLink endpoint to listen on (default {DEFAULT_LISTEN})")
    parser.add_argument("--flavour", choices=[f.value for f in Flavour],
                        default=Flavour.ARDUPILOT.value, help="autopilot to impersonate")
    parser.add_argument("--system-id", type=int, default=1, metavar="N",
                        help="MAVLink system id (default 1; the component is always 1)")
    parser.add_argument("--start-disarmed", action="store_true",
                        help="start disarmed (default: armed)")
    parser.add_argument("--override-timeout", type=_positive, default=None, metavar="S",
                        help="PX4: neutral after S seconds without commands (default: config, "
                             "1 s); ArduSub: RC_OVERRIDE_TIME (default 3 s)")
    parser.add_argument("--telemetry-rate", type=_positive, default=None, metavar="HZ",
                        help="ATTITUDE/LOCAL_POSITION_NED/SERVO_OUTPUT_RAW/TAU_B rate "
                             "(default: config); must divide the physics rate")
    parser.add_argument("--speed", type=_positive, default=1.0, metavar="X",
                        help="simulation time per wall-clock time (default 1)")
    parser.add_argument("--lockstep", action="store_true",
                        help="advance one output period per accepted thruster command (one for "
                             "commands that arrive together), never on its own (deterministic)")
    parser.add_argument("--duration", type=_positive, default=None, metavar="S",
                        help="stop after S wall-clock seconds (default: run until SIGINT/SIGTERM)")
    parser.add_argument("--rc-first-channel", type=int, default=9, metavar="N",
                        choices=range(1, 19),
                        help="PX4 flavour: RC override channel that drives output 1 (default 9; "
                             "1 = channel k drives output k); ArduSub: see SERVOn_FUNCTION")
    ardusub = parser.add_argument_group("ArduSub flavour")
    ardusub.add_argument("--param", action="append", default=[], type=_assignment,
                         metavar="NAME=VALUE",
                         help="set an autopilot parameter at start (repeatable; after the "
                              "config's autopilot.params), e.g. MAV_GCS_SYSID=1")
    ardusub.add_argument("--script", action="store_true", default=None,
                         help="rovalloc.lua is installed in the scripts folder (it runs when "
                              "SCR_ENABLE=1 at boot)")
    ardusub.add_argument("--rc-receiver", choices=[r.value for r in RcReceiver], default=None,
                         help="the RC receiver: none (default: expired overrides are held), "
                              "neutral (reports 1500) or no_pulse (reports 0)")
    ardusub.add_argument("--ftp-root", type=Path, default=None, metavar="DIR",
                         help="directory MAVLink FTP serves (default: in memory)")
    ardusub.add_argument("--legacy-id-names", action="store_true",
                         help="call the id parameters SYSID_THISMAV/SYSID_MYGCS (before 4.7)")
    parser.add_argument("--log-level", default="INFO",
                        choices=["DEBUG", "INFO", "WARNING", "ERROR"],
                        help="log threshold on stderr (default INFO)")
    parser.add_argument("--log-format", choices=LOG_FORMATS, default="auto",
                        help="text, journal (syslog priority prefixes), json (one object per "
                        "line); auto: journal when stderr is the journal, else text")


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``sim`` subcommand to ``rovalloc``."""
    parser = subparsers.add_parser(
        "sim", help="run the loopback vehicle simulator (a fake ArduSub/PX4 autopilot)",
        description=_DESCRIPTION,
    )
    add_arguments(parser)
    parser.set_defaults(func=run_sim)


async def _serve(autopilot: SimAutopilot, duration_s: float | None) -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    installed: list[signal.Signals] = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            loop.add_signal_handler(sig, stop.set)
            installed.append(sig)
        except (NotImplementedError, RuntimeError):  # not the main thread
            pass
    if duration_s is not None:
        loop.call_later(duration_s, stop.set)
    try:
        await autopilot.run(stop)
    finally:
        for sig in installed:
            loop.remove_signal_handler(sig)


async def _main_async(args: argparse.Namespace) -> int:
    try:
        config = load_sim_config(args.sim_config)
        if args.telemetry_rate is not None:
            timing = dataclasses.replace(config.timing, telemetry_rate_hz=args.telemetry_rate)
            check_rates(timing, "command line", "--telemetry-rate")
    except SimConfigError as exc:
        print(f"rovalloc sim: {exc}", file=sys.stderr)
        return 2
    options = AutopilotOptions(
        listen=args.listen, flavour=Flavour(args.flavour), system_id=args.system_id,
        start_armed=not args.start_disarmed, lockstep=args.lockstep, speed=args.speed,
        telemetry_rate_hz=args.telemetry_rate, override_timeout_s=args.override_timeout,
        rc_first_channel=args.rc_first_channel, params=MappingProxyType(dict(args.param)),
        script_installed=args.script,
        rc_receiver=None if args.rc_receiver is None else RcReceiver(args.rc_receiver),
        ftp_root=args.ftp_root, legacy_id_names=args.legacy_id_names,
    )
    try:
        autopilot = await SimAutopilot.open(config, options)
    except ValueError as exc:  # a parameter or option the simulated autopilot does not take
        print(f"rovalloc sim: {exc}", file=sys.stderr)
        return 2
    except BridgeError as exc:
        print(f"rovalloc sim: {exc}", file=sys.stderr)
        return 1
    try:
        host, port = autopilot.local_address
        _log.info("sim: %s vehicle %r from %s, %s flavour, %s, listening on %s:%d",
                  "lockstep" if args.lockstep else f"real time x{args.speed:g}",
                  config.vehicle.name, config.source, options.flavour.value,
                  "armed" if options.start_armed else "disarmed", host, port)
        if autopilot.ardusub_parts is not None:
            vehicle, p = autopilot.ardusub, autopilot.ardusub_parts.params
            functions = ",".join(str(int(p.get(f"SERVO{n}_FUNCTION"))) for n in range(1, 9))
            _log.info("sim: ArduSub %s=%d %s=%d SERVO1..8_FUNCTION=%s SCR_ENABLE=%d script %s, "
                      "RC receiver %s", vehicle.ids.own, vehicle.system_id, vehicle.ids.gcs,
                      vehicle.gcs_system_id, functions, int(p.get("SCR_ENABLE")),
                      "running" if autopilot.ardusub_parts.script.running else "not running",
                      vehicle.receiver.value)
        await _serve(autopilot, args.duration)
        _log.info("%s", autopilot.status_line())
        _log.info("sim: stopped; counters %s", autopilot.counters.as_dict())
        if autopilot.ardusub_parts is not None:
            _log.info("sim: ArduSub counters %s; button presses %s",
                      autopilot.ardusub.counters.as_dict(), autopilot.button_presses())
    finally:
        autopilot.close()
    return 0


def run_sim(args: argparse.Namespace) -> int:
    """Run the simulator for parsed ``args``; returns the exit status (2: bad config)."""
    # an embedding process (a test) keeps its own handlers
    setup_logging(args.log_level, args.log_format, force=False)
    if not 1 <= args.system_id <= 255:
        print(f"rovalloc sim: --system-id must be in 1..255, got {args.system_id}",
              file=sys.stderr)
        return 2
    return asyncio.run(_main_async(args))


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m simulator`` (the same options as ``rovalloc sim``)."""
    parser = argparse.ArgumentParser(prog="python -m simulator", description=_DESCRIPTION)
    add_arguments(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m simulator``."""
    return run_sim(build_parser().parse_args(argv))
