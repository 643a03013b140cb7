"""`rovalloc web`: the vehicle's page, served by its own process.

    rovalloc web --config config/daemon.yaml --daemon udpout:127.0.0.1:14550 \\
                 --status-file /run/rovalloc/status.json --autopilot udpout:127.0.0.1:14770

It talks to the daemon as a ground station does (`service.web.link`) and never runs inside
the daemon: a crash or a slow browser here cannot touch the thrust path.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import os
import sys
from pathlib import Path
from typing import Any

from service.errors import ServiceError

__all__ = ["register", "serve"]

_log = logging.getLogger(__name__)
EXIT_USAGE = 2


def register(subparsers: Any) -> None:
    """Add the `web` subcommand to the `rovalloc` parser."""
    from service.autopilot.setup_cli import DEFAULT_CONFIG

    p = subparsers.add_parser("web", help="serve the vehicle's web page (live view, tuning, "
                              "vehicle, autopilot set-up, thruster test, dive log)")
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG,
                   help="the daemon's YAML (its vehicle, parameters, system id)")
    p.add_argument("--daemon", required=True,
                   help="the daemon's ground-station link, as a ground station reaches it "
                   "(udpout:HOST:PORT)")
    p.add_argument("--listen", default="127.0.0.1:8080",
                   help="HOST:PORT to serve the page on (default 127.0.0.1:8080; "
                   "0.0.0.0:PORT for the tether network)")
    p.add_argument("--status-file", type=Path, default=None,
                   help="the daemon's status file (preflight findings; dives beside it)")
    p.add_argument("--autopilot", default=None,
                   help="the autopilot link for the set-up table (setup-autopilot's --autopilot)")
    p.add_argument("--token-file", type=Path, default=None,
                   help="a file whose first line is the access token every request must carry")
    p.add_argument("--no-motor-test", action="store_true", help="turn the thruster test off")
    p.add_argument("--no-apply", action="store_true",
                   help="turn off applying the autopilot set-up")
    p.add_argument("--no-mqtt", action="store_true",
                   help="do not read the daemon's MQTT telemetry, even when its config enables "
                   "MQTT")
    p.add_argument("--log-level", default="INFO",
                   help="DEBUG, INFO, WARNING or ERROR (default INFO)")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from mavlink_bridge.log_setup import setup_logging
    from service.web.app import WebSettings

    setup_logging(args.log_level.upper())
    host, sep, port_text = args.listen.rpartition(":")
    if not sep or not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        print(f"--listen: expected HOST:PORT, got {args.listen!r}", file=sys.stderr)
        return EXIT_USAGE
    token = None
    if args.token_file is not None:
        try:
            token = args.token_file.read_text().splitlines()[0].strip()
        except (OSError, IndexError) as exc:
            print(f"{args.token_file}: cannot read a token: {exc}", file=sys.stderr)
            return EXIT_USAGE
    settings = WebSettings(config_path=args.config, autopilot_url=args.autopilot,
                           status_file=args.status_file, token=token,
                           allow_motor_test=not args.no_motor_test,
                           allow_apply=not args.no_apply, mqtt=not args.no_mqtt)
    try:
        asyncio.run(serve(settings, args.daemon, host or "127.0.0.1", int(port_text)))
    except KeyboardInterrupt:
        return 0
    except ServiceError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_USAGE
    return 0


async def serve(settings: Any, daemon_url: str, host: str, port: int) -> None:
    """Load the files, open the link, serve until cancelled (raises ServiceError)."""
    import signal

    from allocator import AllocatorError, load_vehicle
    from mavlink_bridge import BridgeError
    from service.config.daemon_config import load_service_config
    from service.web.app import WebApp
    from service.web.http import HttpServer
    from service.web.link import DaemonLink
    from service.web.vehicle_data import parameter_groups, vehicle_drawing

    try:
        config = load_service_config(settings.config_path)
        vehicle = load_vehicle(config.vehicle_path)
    except (AllocatorError, ValueError) as exc:
        raise ServiceError(str(exc)) from exc
    link = DaemonLink(daemon_url, system_id=config.identity.system_id,
                      component_id=config.identity.component_id)
    try:
        await link.open()
    except BridgeError as exc:
        raise ServiceError(f"--daemon {daemon_url}: {exc}") from exc
    stop = asyncio.Event()
    watch, watching = None, None
    if settings.mqtt and config.mqtt.enabled:
        from service.mqtt.watch import TelemetryWatch

        watch = TelemetryWatch(config.mqtt, vehicle.name, client_id=f"rovalloc-web-{os.getpid()}")
        watching = asyncio.get_running_loop().create_task(watch.run(stop), name="mqtt")
    app = WebApp(link, settings, vehicle_drawing(vehicle), parameter_groups(config, vehicle),
                 watch)
    server = HttpServer(app.handle, host, port)
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    try:
        bound = await server.start()
        # one line a launcher (and `make run`) reads the address from
        print(f"rovalloc web: serving http://{bound[0]}:{bound[1]}/", flush=True)
        _log.info("page on http://%s:%d/, daemon %s", bound[0], bound[1], daemon_url)
        await stop.wait()
    finally:
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.remove_signal_handler(sig)
        stop.set()
        server.close()
        link.close()
        if watching is not None:
            await asyncio.wait({watching}, timeout=2.0)
        await asyncio.sleep(0.1)  # the cut connections' handlers finish
