"""`rovalloc demo` (what `make run` does): simulator, daemon and a scripted pilot on loopback.

Starts the loopback simulator and the daemon as separate processes on free 127.0.0.1 ports
(`demo.stack`), then plays a pilot from a ground station (system 255): arm, forward,
yaw, sway, dive, a combined demand beyond what the thrusters can give, sticks centred, disarm.
A live table shows sticks, demanded / feasible / achieved wrench, scale, thrust and PWM per
thruster, speed and heading (one line per phase instead when stdout is not a terminal). At the
end the daemon is stopped (it commands neutral on the way out), the demo checks from the
simulator's own SERVO_OUTPUT_RAW that every thruster sits at neutral, stops the simulator and
writes a PNG plot (trajectory, thrusts, scale over time). Beside them the vehicle's page,
`rovalloc web`, runs against the demo's daemon (`demo.page`; 127.0.0.1:8080 unless `--web` says
otherwise) and its address is printed at the start and shown in the table; a taken port is
reported and the demo carries on without the page, which is stopped before the daemon.

Ctrl-C (SIGINT) or SIGTERM ends it early the same way: no more pilot input, SIGINT to the
daemon, neutral checked at the simulator, plot of what was recorded; exit status 130.
Exit status 0 after a full run, 1 when something failed (a process, no telemetry, thrusters
not neutral at the end), 2 for a bad vehicle or simulation file.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import os
import signal
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from allocator import Allocator, AllocatorError, Distribution, Feasibility, Vehicle, load_vehicle
from demo.page import DEFAULT_WEB_HOST, DEFAULT_WEB_PORT, VehiclePage
from demo.stack import (
    DEFAULT_SIM_CONFIG,
    DEFAULT_VEHICLE,
    LoopbackStack,
    StackError,
    StackOptions,
)
from demo.station import GroundStation, SimMonitor
from demo.view import (
    ANSI_HOME_CLEAR,
    Frame,
    phase_line,
    render_table,
    thruster_labels,
    write_plot,
)
from mavlink_bridge import BridgeError
from mavlink_bridge.log_setup import setup_logging
from service.config.daemon_config import load_service_config
from service.errors import ConfigError
from service.pilot.mapping import PilotMapper

__all__ = ["SCRIPT", "Phase", "register", "run_demo"]

_log = logging.getLogger(__name__)

EXIT_OK, EXIT_FAILED, EXIT_CONFIG, EXIT_INTERRUPTED = 0, 1, 2, 130
_STICK_PERIOD_S = 0.05  # MANUAL_CONTROL at 20 Hz, about what a ground station sends
_DRAW_PERIOD_S = 0.25
_TELEMETRY_WAIT_S = 15.0
_PAGE_WAIT_S = 10.0


@dataclass(frozen=True)
class Phase:
    """One step of the pilot script: sticks held for `duration_s` of simulation time."""

    name: str
    duration_s: float
    x: int = 0
    y: int = 0
    z: int = 500  # ArduSub's 0..1000, 500 = neutral; below = down
    r: int = 0
    mode: int | None = None  # the pilot assist mode asked for at the start (ArduSub's numbers)


# Moderate sticks so that each manoeuvre is easy to follow on the table and in the plot; the
# vehicle has no attitude controller here (like ArduSub's MANUAL mode), so it pitches and rolls
# a little under surge and sway. The fifth demand is beyond what the thrusters can give.
_MANUAL = 19  # ArduSub's custom mode number of MANUAL
SCRIPT: tuple[Phase, ...] = (
    Phase("sticks centred, armed", 3.0),
    Phase("forward 50 %", 7.0, x=500),
    Phase("yaw right 20 %", 5.0, r=200),
    Phase("sway right 50 %", 5.0, y=500),
    Phase("dive 50 %", 5.0, z=250),
    Phase("full forward + full yaw", 6.0, x=1000, r=1000),
    Phase("sticks centred", 4.0),
    # The daemon's DEPTH HOLD: the depth reached is held through full forward + full yaw.
    Phase("DEPTH HOLD, centred", 3.0, mode=2),
    Phase("DEPTH HOLD, full forward + full yaw", 6.0, x=1000, r=1000),
    Phase("MANUAL, centred", 3.0, mode=19),
)


_DESCRIPTION = """\
Start the loopback simulator and the daemon on free 127.0.0.1 ports, then fly a scripted pilot
(arm, forward, yaw, sway, dive, a demand beyond the thrusters, sticks centred, disarm) with a
live table, stop the daemon, check at the simulator that every thruster is neutral and write a
plot. The vehicle's page (rovalloc web) runs beside them; its address is printed at the start.
Ctrl-C ends it early the same way.

exit status: 0 full run, 1 something failed, 2 bad vehicle or simulator file, 130 interrupted"""


def register(subparsers: Any) -> None:
    """Add the `demo` subcommand to the `rovalloc` parser."""
    p = subparsers.add_parser(
        "demo", help="simulator + daemon + scripted pilot on loopback, with a live table",
        description=_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--vehicle", type=Path, default=DEFAULT_VEHICLE, metavar="FILE",
                   help="vehicle YAML (default: the shipped bluerov2.yaml)")
    p.add_argument("--sim-config", type=Path, default=DEFAULT_SIM_CONFIG, metavar="FILE",
                   help="simulator YAML; its vehicle is replaced by --vehicle "
                        "(default: the shipped sim_bluerov2.yaml)")
    p.add_argument("--out", type=Path, default=Path("out/demo.png"), metavar="PNG",
                   help="plot to write (default out/demo.png); configs and logs go to "
                        "demo-run/ beside it")
    p.add_argument("--duration-scale", type=float, default=1.0, metavar="S",
                   help="wall-clock time per script second, 0.05..10; the simulator runs at "
                        "speed 1/S so the motion is the same (default 1: about 40 s)")
    p.add_argument("--feasibility", choices=[f.value for f in Feasibility],
                   default=Feasibility.EXACT.value, help="the daemon's stage 1 (default exact)")
    p.add_argument("--sim-override-timeout", type=float, default=None, metavar="S",
                   help="the simulator's own command timeout, simulation seconds "
                        "(default: the simulation file's)")
    p.add_argument("--web", default=f"{DEFAULT_WEB_HOST}:{DEFAULT_WEB_PORT}",
                   metavar="HOST:PORT",
                   help="where the vehicle's page (rovalloc web) listens (default "
                        f"{DEFAULT_WEB_HOST}:{DEFAULT_WEB_PORT}; port 0: the OS chooses); a "
                        "taken port is reported and the demo runs without the page")
    p.add_argument("--no-web", action="store_true", help="do not start the vehicle's page")
    p.add_argument("--plain", action="store_true",
                   help="one line per phase even on a terminal (no live table)")
    p.set_defaults(func=run_demo)


@dataclass
class _Outcome:
    interrupted: bool = False
    neutral: bool = False
    neutral_pwm: tuple[int, ...] | None = None
    daemon_exit: int | None = None


class _Demo:
    """One run: the stack, the station, the script and the screen."""

    def __init__(self, args: argparse.Namespace, vehicle: Vehicle, stack: LoopbackStack,
                 out: TextIO, page: VehiclePage | None = None) -> None:
        self.args = args
        self.page = page
        self.vehicle = vehicle
        self.stack = stack
        self.out = out
        self.scale_t = float(args.duration_scale)
        self.live = not args.plain and out.isatty() and os.environ.get("TERM") != "dumb"
        self.labels = thruster_labels(vehicle)
        self.channels = [t.channel for t in vehicle.thrusters]
        daemon_config = load_service_config(stack.daemon_config_path)
        self.mapper = PilotMapper(daemon_config.pilot)
        self.allocator = Allocator(
            vehicle, Feasibility(args.feasibility), Distribution.MIN_NORM,
            compensate_coupling=daemon_config.allocation.compensate_coupling)
        self.dofs = tuple(sorted({i for s in vehicle.subsystems for i in s.dofs}))
        self.station: GroundStation | None = None
        self.title = f"rovalloc demo: {vehicle.name}, stage 1 {args.feasibility} + min_norm"
        self.links = (f"simulator udpin:127.0.0.1:{stack.sim_port}   daemon gcs "
                      f"udpin:{stack.gcs_address[0]}:{stack.gcs_address[1]}")

    def say(self, text: str) -> None:
        self.out.write(text + "\n")
        self.out.flush()

    def frame(self, k: int, elapsed_s: float) -> Frame:
        phase = SCRIPT[k]
        tau_d = self.mapper.wrench(phase.x, phase.y, phase.z, phase.r).copy()
        modes = [p.mode for p in SCRIPT[:k + 1] if p.mode is not None]
        return Frame(self.title, self.links, k, len(SCRIPT), phase.name, elapsed_s / self.scale_t,
                     sum(p.duration_s for p in SCRIPT), (phase.x, phase.y, phase.z, phase.r),
                     self.allocator.allocate(tau_d), self.dofs,
                     assisted=bool(modes) and modes[-1] != _MANUAL)

    def draw(self, frame: Frame) -> None:
        assert self.station is not None
        self.out.write(ANSI_HOME_CLEAR + render_table(frame, self.station.view, self.labels,
                                                      self.channels))
        self.out.flush()

    async def fly(self, stop: asyncio.Event) -> bool:
        """Play the script; True when interrupted."""
        station = self.station
        assert station is not None
        loop = asyncio.get_running_loop()
        t0 = loop.time()
        phase_end = t0
        next_hb = t0
        for k, phase in enumerate(SCRIPT):
            station.phase = k
            phase_end += phase.duration_s * self.scale_t
            next_send = next_draw = loop.time()
            if phase.mode is not None:
                station.send_mode(phase.mode)
            while (now := loop.time()) < phase_end and not stop.is_set():
                if now >= next_send:
                    station.send_sticks(phase.x, phase.y, phase.z, phase.r)
                    next_send += _STICK_PERIOD_S
                if now >= next_hb:
                    station.send_heartbeat()
                    next_hb += 1.0
                if self.live and now >= next_draw:
                    self.draw(self.frame(k, now - t0))
                    next_draw += _DRAW_PERIOD_S
                wake = min(next_send, phase_end, next_draw if self.live else phase_end)
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(stop.wait(), max(0.0, wake - loop.time()))
            if stop.is_set():
                return True
            if not self.live:
                self.say(phase_line(self.frame(k, loop.time() - t0), station.view))
        if self.live:
            self.draw(self.frame(len(SCRIPT) - 1, loop.time() - t0))
        return False

    async def session(self) -> _Outcome:
        """Fly, then stop the daemon and check the thrusters at the simulator."""
        loop = asyncio.get_running_loop()
        stop = asyncio.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        outcome = _Outcome()
        # the page comes up while the station waits for the vehicle
        page_url = asyncio.create_task(self.page.wait_url(_PAGE_WAIT_S)) if self.page else None
        try:
            self.station = await GroundStation.open(self.stack.gcs_address,
                                                    self.vehicle.n_thrusters)
            if not await self.station.wait_vehicle(_TELEMETRY_WAIT_S):
                raise StackError("no vehicle telemetry forwarded by the daemon")
            if page_url is not None:
                self.show_page(await page_url)
            if not await self.station.command_arm(True):
                raise StackError("the daemon did not accept the arm command")
            outcome.interrupted = await self.fly(stop)
            if not outcome.interrupted:
                self.station.send_sticks(0, 0, 500, 0)
                await self.station.command_arm(False, timeout_s=2.0)
        finally:
            # every way out: no more pilot input, the daemon commands neutral as it exits
            if self.station is not None:
                self.station.close()
            if page_url is not None and not page_url.done():
                page_url.cancel()
                await asyncio.gather(page_url, return_exceptions=True)
            if self.page is not None:  # a ground station of the daemon: it goes first
                await asyncio.to_thread(self.page.stop)
            sig = signal.SIGINT if outcome.interrupted or stop.is_set() else signal.SIGTERM
            outcome.daemon_exit = await asyncio.to_thread(self.stack.stop_daemon, sig)
            outcome.neutral_pwm = await self._thrusters_after_daemon()
            await asyncio.to_thread(self.stack.stop_sim)
            for s in (signal.SIGINT, signal.SIGTERM):
                loop.remove_signal_handler(s)
        neutral_us = self.vehicle.pwm_neutral_us
        outcome.neutral = outcome.neutral_pwm is not None and all(
            outcome.neutral_pwm[c - 1] == neutral_us for c in self.channels)
        return outcome

    def show_page(self, url: str | None) -> None:
        """The page's address on its own line, and in the table's link line."""
        assert self.page is not None
        if url is None:
            self.say(f"vehicle page: not started ({self.page.failure()}); "
                     "the demo carries on without it")
            return
        self.links += f"\nvehicle page: {url}"
        self.say(f"vehicle page: {url}")

    async def _thrusters_after_daemon(self) -> tuple[int, ...] | None:
        if self.stack.sim is None or self.stack.sim.poll() is not None:
            return None
        try:
            monitor = await SimMonitor.open(self.stack.sim_address)
        except BridgeError:
            return None
        try:
            return await monitor.next_servo_output(3.0)
        finally:
            monitor.close()

    def report(self, outcome: _Outcome) -> int:
        """Final lines and the plot; returns the exit status."""
        pwm = outcome.neutral_pwm
        shown = "none received" if pwm is None else " ".join(
            str(pwm[c - 1]) for c in self.channels)
        if outcome.neutral:
            self.say(f"daemon stopped (exit {outcome.daemon_exit}); thrusters neutral: the "
                     f"simulator applies\n  {shown} us")
        else:
            self.say(f"WARNING: daemon stopped (exit {outcome.daemon_exit}) but thrusters not "
                     f"verified neutral:\n  {shown}")
        station = self.station
        if station is not None and station.recording:
            path = write_plot(station.recording, [p.name for p in SCRIPT], self.labels,
                              self.args.out, self.title)
            self.say(f"plot: {path}")
        self.say(f"configs and logs: {self.stack.work_dir}")
        if not outcome.neutral:
            return EXIT_FAILED
        return EXIT_INTERRUPTED if outcome.interrupted else EXIT_OK


def run_demo(args: argparse.Namespace) -> int:
    """Run the demo for parsed `args`; returns the process exit status."""
    setup_logging(logging.WARNING, force=False)
    if not 0.05 <= args.duration_scale <= 10.0:
        sys.stderr.write(f"rovalloc demo: --duration-scale must be in 0.05..10, "
                         f"got {args.duration_scale}\n")
        return EXIT_CONFIG
    try:
        vehicle = load_vehicle(args.vehicle)
    except (AllocatorError, OSError) as exc:
        sys.stderr.write(f"rovalloc demo: {exc}\n")
        return EXIT_CONFIG
    options = StackOptions(
        vehicle_path=args.vehicle, sim_config_path=args.sim_config,
        feasibility=Feasibility(args.feasibility), sim_speed=1.0 / args.duration_scale,
        sim_override_timeout_s=args.sim_override_timeout)
    web = None if args.no_web else _listen_address(args.web)
    if web == ("", 0):
        sys.stderr.write(f"rovalloc demo: --web: expected HOST:PORT, got {args.web!r}\n")
        return EXIT_CONFIG
    stack = LoopbackStack(options, args.out.resolve().parent / "demo-run")
    out = sys.stdout
    try:
        stack.start()
    except (StackError, OSError, ConfigError) as exc:
        sys.stderr.write(f"rovalloc demo: {exc}\n")
        return EXIT_FAILED
    except KeyboardInterrupt:  # start() has stopped what it had started
        return EXIT_INTERRUPTED
    page = None if web is None else VehiclePage(stack, *web)
    try:
        demo = _Demo(args, vehicle, stack, out, page)
        sim_pid = stack.sim.pid if stack.sim else "-"
        daemon_pid = stack.daemon.pid if stack.daemon else "-"
        demo.say(f"{demo.title}\n{demo.links}\nsimulator pid {sim_pid}, daemon pid {daemon_pid}; "
                 f"script {sum(p.duration_s for p in SCRIPT):.0f} s x {args.duration_scale:g}")
        if page is not None and (refused := page.start()) is not None:
            demo.say(f"vehicle page: not started ({refused}); the demo carries on without it")
            demo.page = None
        outcome = asyncio.run(demo.session())
    except (StackError, BridgeError) as exc:
        sys.stderr.write(f"rovalloc demo: {exc}\n{stack.log_tail(stack.daemon_log)}\n")
        return EXIT_FAILED
    except KeyboardInterrupt:  # before the signal handlers were in place: stop() below
        sys.stderr.write("rovalloc demo: interrupted\n")
        return EXIT_INTERRUPTED
    finally:
        if page is not None:
            page.stop()
        stack.stop()
    return demo.report(outcome)


def _listen_address(text: str) -> tuple[str, int]:
    """HOST:PORT parsed; ("", 0) when it is not one."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        return ("", 0)
    return (host, int(port))
