"""`rovalloc setup-autopilot`: show what the autopilot needs for our output mode, and set it.

    rovalloc setup-autopilot --autopilot udpout:192.168.2.2:14770            # look only
    rovalloc setup-autopilot --autopilot tcp:127.0.0.1:5760 --apply          # SITL: fix it all

What the daemon needs is read from its config (`--config`, default the shipped
config/daemon.yaml, and the vehicle file it names); `--mode` overrides its `output.mode`. The
rules are `service.autopilot.requirements`, the same the daemon's preflight applies; the run
itself is `service.autopilot.setup_run`.

Exit status: 0 everything matches at the end; 1 something still does not, or the autopilot did
not answer within `--timeout`; 2 a bad command line or config (one line on stderr).
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from service.data import shipped_file

__all__ = ["DEFAULT_CONFIG", "EXIT_USAGE", "register", "setup_command"]

EXIT_USAGE = 2
DEFAULT_CONFIG = shipped_file("daemon.yaml")
_MODES = ("script", "rc_override", "servo")
_NET_URL = re.compile(r"^(udpin|udpout|udp|tcp|tcpin):([^:]+|\[[0-9a-fA-F:]+\]):(\d{1,5})$")


_Value = TypeVar("_Value", int, float)


def _within(convert: Callable[[str], _Value], low: _Value, high: _Value, expected: str,
            unit: str = "") -> Callable[[str], _Value]:
    """An argparse type: `convert` the text, refuse it outside [low, high]."""
    def parse(text: str) -> _Value:
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"must be within {low:g} .. {high:g}{unit}, got {text!r}")
        return value
    return parse


_positive_seconds = _within(float, 0.5, 600.0, "seconds", " s")
_system_id = _within(int, 1, 255, "a system id")


def register(subparsers: Any) -> None:
    """Add the `setup-autopilot` subcommand to the `rovalloc` parser."""
    from service.autopilot.tool_link import TOOL_COMPONENT_ID, TOOL_SYSTEM_ID

    p = subparsers.add_parser(
        "setup-autopilot",
        help="check (and with --apply, set) the autopilot parameters and script our output "
             "mode needs",
        description="Connect to the autopilot, read the parameters that decide whether the "
        "daemon's commands reach the thrusters, and print what is needed against what is set. "
        "With --apply, write each needed value (read back), install our Lua script over MAVLink "
        "FTP in script mode, and reboot the autopilot when a change takes effect only at boot. "
        f"Speaks as system {TOOL_SYSTEM_ID}, component {TOOL_COMPONENT_ID} (a ground-station "
        "component; neither the vehicle's id nor ArduSub's ground-station id 255). Exit status: "
        "0 everything matches, 1 something does not or no answer, 2 bad command line or config.",
    )
    p.add_argument("--autopilot", required=True, metavar="URL",
                   help="the autopilot's MAVLink link: udpin:HOST:PORT (listen), "
                        "udpout:HOST:PORT, tcp:HOST:PORT (SITL: tcp:127.0.0.1:5760) or a "
                        "serial device such as /dev/ttyACM0")
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG, metavar="FILE",
                   help="the daemon config whose needs are checked (its output mode, ids, "
                        "output rate and vehicle file); default: the shipped daemon.yaml")
    p.add_argument("--mode", choices=_MODES,
                   help="check for this output mode instead of the config's output.mode")
    p.add_argument("--apply", action="store_true",
                   help="write what is needed (PARAM_SET, read back), install the script, "
                        "reboot when needed; without it nothing is written")
    p.add_argument("--no-upload", dest="upload", action="store_false",
                   help="with --apply in script mode: do not install rovalloc.lua over MAVLink "
                        "FTP (install it yourself, e.g. with BlueOS's file browser)")
    p.add_argument("--reboot", action=argparse.BooleanOptionalAction, default=True,
                   help="with --apply: reboot the autopilot when a changed parameter or the "
                        "script takes effect only at boot (default: reboot; never while armed)")
    p.add_argument("--timeout", type=_positive_seconds, default=10.0, metavar="S",
                   help="how long to wait for each answer of the autopilot: its HEARTBEAT, a "
                        "parameter, an FTP reply; a reboot may take 3 x S (default 10)")
    p.add_argument("--scripts-dir", metavar="DIR",
                   help="the autopilot's scripts folder (default: ask it; /APM/scripts on a "
                        "board's SD card, scripts on SITL)")
    p.add_argument("--source-system", type=_system_id, default=TOOL_SYSTEM_ID, metavar="N",
                   help=f"the MAVLink system id this tool speaks as (default {TOOL_SYSTEM_ID}); "
                        "keep it different from the vehicle's and the ground station's")
    p.set_defaults(func=setup_command)


def _valid_url(url: str) -> str | None:
    """None when `url` is a link mavutil can open, else why not."""
    match = _NET_URL.match(url)
    if match:
        port = int(match.group(3))
        return None if 0 < port < 65536 else f"port must be 1..65535, got {port}"
    if url.startswith(("/dev/", "COM")) or Path(url).is_char_device():
        return None
    return ("expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a serial device, "
            f"got {url!r}")


def _usage_error(text: str) -> int:
    print(f"rovalloc setup-autopilot: {text}", file=sys.stderr)
    return EXIT_USAGE


def setup_command(args: argparse.Namespace) -> int:
    """Run `setup-autopilot` for parsed `args`; returns the exit status."""
    from allocator import VehicleConfigError, load_vehicle
    from service.autopilot.requirements import settings_from_config
    from service.autopilot.script import SCRIPT_NAME, SCRIPT_VERSION, script_text
    from service.autopilot.script_install import ScriptFile
    from service.autopilot.setup_run import SetupOptions, run_setup
    from service.config.daemon_config import OutputMode, load_service_config
    from service.errors import ConfigError

    problem = _valid_url(args.autopilot)
    if problem is not None:
        return _usage_error(f"--autopilot: {problem}")
    try:
        config = load_service_config(args.config)
        vehicle = load_vehicle(config.vehicle_path)
    except (ConfigError, VehicleConfigError) as exc:
        return _usage_error(str(exc))
    if args.mode is not None:
        config = config.replace(output=dataclasses.replace(config.output,
                                                           mode=OutputMode(args.mode)))
    settings = settings_from_config(config, vehicle, script_version=float(SCRIPT_VERSION))
    script = ScriptFile(SCRIPT_NAME, script_text().encode("utf-8"), float(SCRIPT_VERSION))
    options = SetupOptions(
        url=args.autopilot, apply=args.apply, upload=args.upload, reboot=args.reboot,
        timeout_s=args.timeout, scripts_dir=args.scripts_dir, source_system=args.source_system,
    )
    return run_setup(options, settings, script, sys.stdout, sys.stderr)
