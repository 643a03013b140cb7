"""The daemon's main loop: pilot input → allocation → autopilot, plus the side loops around it.

Hot path (synchronous, in the GCS endpoint's on_message callback; no awaits, no logging):
route → `ThrustControl.on_manual_control` (pilot mapping → allocate → send) → the pilot's
buttons on to the autopilot (`AutopilotLink`). The output loop resends the command in force
whenever nothing went out for an `OUT_RATE_HZ` period (deadlines, `service.daemon.pacing`) so the
autopilot's override timeout never lapses, and enforces the pilot-input failsafe. Arming
commands (gated by the autopilot preflight), parameters and forwarding between the links are
handled here too; a frame is never forwarded back to the peer it came from.

Tasks (one `asyncio.TaskGroup`, named): ``output`` (refresh, failsafe, systemd watchdog),
``preflight`` (the autopilot check, again after each autopilot reboot), ``heartbeat`` (1 Hz),
``telemetry`` (≤ 10 Hz), ``live`` (the live frame a ground-station page draws, 20 Hz,
`service.daemon.live_view`), ``dives`` (the dive log, `service.daemon.dive_log`), ``status``
(status file 1 Hz, counters log), ``rebuild`` (a new Allocator off the hot path for a
parameter or the battery's voltage), ``mqtt`` (when enabled), ``stop`` (waits for a stop
signal: SIGTERM, SIGINT, SIGHUP or SIGQUIT, see `service.daemon.stop_signals`; the signal
itself commands neutral at once).

Shutdown order, on every exit path: stop taking input → command neutral → say goodbye
(systemd STOPPING=1, STATUSTEXT, MQTT goodbye as its task ends) → close transports. A crash of
any task commands neutral at once, then the group unwinds and the exception propagates.
"""

from __future__ import annotations

import asyncio
import gc
import logging
import signal
import time
from collections.abc import Awaitable, Callable
from typing import Any

from allocator import Vehicle
from mavlink_bridge import (
    Clock,
    MavlinkEndpoint,
    Router,
    SigningConfig,
    command_ack,
    mavlink2,
    statustext,
)
from mavlink_bridge.memory import MemoryNetwork
from mavlink_bridge.ratelimit import RateLimitedLog
from service import version
from service.autopilot.preflight import Preflight, PreflightState
from service.config.daemon_config import ServiceConfig
from service.daemon.announce import Announcer
from service.daemon.autopilot_link import AutopilotLink
from service.daemon.control import FailsafeEvent, ThrustControl
from service.daemon.dive_log import dive_loop
from service.daemon.identify import answer_identification
from service.daemon.live_view import live_loop
from service.daemon.motor_test import answer_motor_test
from service.daemon.notify import SdNotifier
from service.daemon.position_target import POSITION_TARGETS
from service.daemon.rebuild import rebuild_loop
from service.daemon.status import daemon_status, log_counters, make_mqtt_link, write_daemon_status
from service.daemon.stop_signals import StopSignals
from service.daemon.telemetry import heartbeat_message, subsystem_scale_names, telemetry_messages
from service.errors import ServiceError
from service.params.protocol import ParamProtocol
from service.params.registry import ParameterRegistry

__all__ = ["Daemon"]

_log = logging.getLogger(__name__)
_NEUTRAL_REPEATS = 3  # on the way out: UDP may drop one frame
_GOODBYE_TIMEOUT_S = 3.0
_PARAM_FLUSH_TIMEOUT_S = 2.0
_FOR_US = POSITION_TARGETS | {"COMMAND_LONG"}  # handled here when addressed to us (+ PARAM_*)


class _StopRequested(Exception):
    """Raised inside the task group to end it after a stop signal."""


class Daemon:
    """One running thrust allocator; `await run()` until a stop signal or `request_stop()`."""

    def __init__(
        self,
        config: ServiceConfig,
        vehicle: Vehicle,
        registry: ParameterRegistry,
        *,
        signing: SigningConfig | None = None,
        notifier: SdNotifier | None = None,
        clock: Clock = time.monotonic,
        network: MemoryNetwork | None = None,
    ) -> None:
        """Build everything that needs no I/O (the first Allocator included).

        ``clock`` (s) is the time of every decision of the daemon (failsafe, pacing, preflight,
        assists, battery, the side loops) and of its links; on an event loop that keeps
        simulated time (`simulator.virtual_time`) pass ``loop.time``, and ``network`` (an
        in-memory transport) instead of UDP. Wall-clock labels (``time_unix``) stay wall clock.

        Raises:
            ConfigError: the config and vehicle do not fit (channels, MQTT credentials).
        """
        self.config = config
        self.vehicle = vehicle
        self.registry = registry
        self.signing = signing
        self.notifier = notifier or SdNotifier()
        self.clock = clock
        self.network = network
        self.started_s = clock()  # the daemon's boot, on its clock (uptime, time_boot_ms)
        self.control = ThrustControl(config, vehicle, registry, clock=clock)
        self.link = AutopilotLink(config, vehicle, self.control, say=self._say,
                                  armed_changed=self._armed_changed, clock=clock)
        self.link.preflight.listeners.append(self._on_preflight)
        self.system_id = config.identity.system_id
        self.component_id = config.identity.component_id
        self._router = Router(system_id=self.system_id, component_id=self.component_id)
        self._gcs_ids = frozenset(config.pilot.gcs_system_ids)
        self.params = ParamProtocol(
            registry, system_id=self.system_id, component_id=self.component_id, clock=clock
        )
        self.gcs: MavlinkEndpoint | None = None
        self.autopilot: MavlinkEndpoint | None = None
        self._accepting = False
        self._stopping = False
        self._stop = asyncio.Event()
        self._rl = RateLimitedLog(_log, 10.0)
        self._announce = Announcer(self._say)
        self._mqtt_stop = asyncio.Event()
        self._mqtt = make_mqtt_link(self)  # raises ConfigError (password, TLS) before start
        self._mqtt_task: asyncio.Task[None] | None = None
        # start-up conditions for the pilot: logged, in the status file, STATUSTEXT once heard
        self.warnings: list[str] = [w for w in (registry.load_warning,) if w is not None]
        self._warnings_unsaid = bool(self.warnings)

    # ------------------------------------------------------------------ input

    def _on_gcs(self, msg: Any, peer: Any, endpoint: MavlinkEndpoint) -> None:
        if not self._accepting:
            return
        for_us = self._router.route(msg, endpoint, self.autopilot, peer)
        mtype = msg.get_type()
        if mtype == "MANUAL_CONTROL":
            if self.control.on_manual_control(msg, endpoint):
                self.link.on_manual_control(msg)
        elif not for_us or not (mtype in _FOR_US or mtype.startswith("PARAM_")):
            return
        elif msg.get_srcSystem() not in self._gcs_ids:
            # arming and tuning are the pilot's: the same senders as MANUAL_CONTROL
            self.control.counters.control_wrong_sender += 1
            endpoint.counters.rejected_sender += 1
        elif mtype in _FOR_US and not self.control.order.admit(
                (msg.get_srcSystem(), msg.get_srcComponent()), msg.get_seq(), endpoint.rx_time_s):
            return  # older than, or a copy of, a command applied from its sender: counted there
        elif mtype == "COMMAND_LONG":
            self._on_command(msg)
        elif mtype in POSITION_TARGETS:
            self.control.assists.on_position_target(msg, self.system_id, self.component_id)
        else:
            self.params.handle(msg, peer)

    def _on_shared(self, msg: Any, peer: Any, endpoint: MavlinkEndpoint) -> None:
        if (msg.get_srcSystem(), msg.get_srcComponent()) == self.link.ids:
            self._on_autopilot(msg, peer, endpoint)
        else:
            self._on_gcs(msg, peer, endpoint)

    def _on_autopilot(self, msg: Any, peer: Any, endpoint: MavlinkEndpoint) -> None:
        if not self._accepting:
            return
        for_us = self._router.route(msg, endpoint, self.gcs, peer)
        if (msg.get_srcSystem(), msg.get_srcComponent()) == self.link.ids:
            mtype = msg.get_type()
            if mtype == "HEARTBEAT":
                self._announce.heartbeat(self.clock())
            elif self.control.on_autopilot(msg, endpoint.rx_time_s):
                return
            if self.link.on_message(msg, for_us):
                self._announce.refused(msg, self.control.output.counters.ack_failures)

    def _on_command(self, msg: Any) -> None:
        if msg.target_component != self.component_id:
            return  # broadcast commands are the autopilot's business (the router forwarded it)
        result = self.control.assists.on_command(msg)  # DO_SET_MODE, or None
        if result is None and msg.command == mavlink2.MAV_CMD_DO_MOTOR_TEST:
            result, text = answer_motor_test(
                self.control, msg, now_s=self.clock(),
                preflight_passed=self.link.preflight.state is PreflightState.PASSED)
            self._say(text, mavlink2.MAV_SEVERITY_INFO if result == 0
                      else mavlink2.MAV_SEVERITY_WARNING)
        if result is None:
            result = answer_identification(msg, self.gcs, self.link.on_command)
        if self.gcs is not None:
            self.gcs.send(command_ack(msg.command, result, target_system=msg.get_srcSystem(),
                                      target_component=msg.get_srcComponent()))

    def _armed_changed(self, why: str) -> None:
        state = "armed" if self.control.arming.armed else "disarmed"
        _log.info("%s (%s)", state, why)
        self._say(f"Thrust allocator {state}", mavlink2.MAV_SEVERITY_INFO)
        # arming never replays an old demand: thrust starts with the next pilot input
        self.control.neutral_now()

    def _on_preflight(self, preflight: Preflight) -> None:
        # the sensor streams, asked for again after every reboot (the intervals are lost)
        if preflight.state is PreflightState.PASSED and self.autopilot is not None:
            for msg in self.control.stream_requests(*self.link.ids):
                self.autopilot.send(msg)

    def _say(self, text: str, severity: int) -> None:
        if self.gcs is not None:
            for msg in statustext(text, severity):
                self.gcs.send(msg)

    # ------------------------------------------------------------------ loops

    async def _output_loop(self) -> None:
        control = self.control
        while True:
            now = self.clock()
            event = control.tick(now)
            if event == FailsafeEvent.LOST:
                _log.warning("pilot input lost for %.2f s: %s", control.timeout_s, control.fs.doing)
                self._say(f"Pilot input lost: {control.fs.doing}", mavlink2.MAV_SEVERITY_CRITICAL)
            elif event == FailsafeEvent.RESUMED:
                _log.info("pilot input resumed")
            if notices := control.take_notices():
                self._announce.notices(notices)
            self.notifier.watchdog_due(now)
            # deadlines, not a fixed sleep: no drift (see service.daemon.pacing)
            await asyncio.sleep(max(0.0, control.next_tick_s() - self.clock()))

    async def _heartbeat_loop(self) -> None:
        while True:
            msg = heartbeat_message(armed=self.control.arming.armed, failsafe=self.control.failsafe,
                                    custom_mode=int(self.control.assists.mode))
            for endpoint in self.endpoints():
                endpoint.send(msg)
            if self._warnings_unsaid and self.gcs is not None and self.gcs.peers:
                self._warnings_unsaid = False
                for text in self.warnings:
                    self._say(text, mavlink2.MAV_SEVERITY_WARNING)
            await asyncio.sleep(1.0)

    async def _telemetry_loop(self) -> None:
        period_s = 1.0 / self.config.telemetry.rate_hz
        while True:
            await asyncio.sleep(period_s)
            if self.gcs is not None and self.gcs.peers:
                names = subsystem_scale_names(self.vehicle)
                uptime_s = self.clock() - self.started_s
                for msg in [*telemetry_messages(self.control.command, names, uptime_s=uptime_s),
                            *self.control.telemetry(), *self.link.buttons.telemetry()]:
                    self.gcs.send(msg)

    async def _status_loop(self) -> None:
        log_every_s = self.config.telemetry.counters_log_s
        next_log_s = self.clock() + log_every_s
        while True:
            await asyncio.sleep(1.0)
            self._announce.check(self.clock())
            write_daemon_status(self, self._rl)
            if (dropped := self.control.order.report(self.clock())) is not None:
                _log.warning("%s", dropped)
            if self.clock() >= next_log_s:
                next_log_s += log_every_s
                log_counters(self.status())

    async def _stop_waiter(self) -> None:
        await self._stop.wait()
        self._begin_shutdown()
        self._mqtt_stop.set()
        if self._mqtt_task is not None:
            # let the MQTT link publish its goodbye before the group is cancelled
            await asyncio.wait({self._mqtt_task}, timeout=_GOODBYE_TIMEOUT_S)
        raise _StopRequested

    def endpoints(self) -> list[MavlinkEndpoint]:
        """The open links, each once (GCS and autopilot may share one socket)."""
        out: list[MavlinkEndpoint] = []
        for endpoint in (self.gcs, self.autopilot):
            if endpoint is not None and endpoint not in out:
                out.append(endpoint)
        return out

    # ------------------------------------------------------------------ status

    @property
    def stopping(self) -> bool:
        """The shutdown has begun (input no longer taken, thrusters neutral)."""
        return self._stopping

    def autopilot_heartbeat(self) -> dict[str, Any]:
        """Whether the autopilot's HEARTBEAT still comes: the status file's
        ``autopilot.heartbeat``, ``heartbeat_age_s`` and ``losses``."""
        return self._announce.autopilot.as_dict(self.clock())

    @property
    def mqtt_counters(self) -> dict[str, int] | None:
        """The MQTT link's counters (None: MQTT not enabled)."""
        return None if self._mqtt is None else self._mqtt.counters

    def status(self) -> dict[str, Any]:
        """The state written to the status file (see `service.daemon.status`)."""
        return daemon_status(self)

    def telemetry(self) -> dict[str, Any]:
        """A telemetry snapshot for MQTT: state, counters and the current allocation."""
        data = self.status()
        data["allocation"] = self.control.command.to_json_dict()
        return data

    # ------------------------------------------------------------------ lifecycle

    def request_stop(self) -> None:
        """Ask `run()` to shut down (what the stop signals do)."""
        self._stop.set()

    def _on_stop_signal(self, sig: signal.Signals) -> None:
        if not self._stop.is_set():
            _log.info("%s: stopping", sig.name)
        if self._accepting:
            self._begin_shutdown()  # neutral now, before the tasks unwind
        self._stop.set()

    def _begin_shutdown(self) -> None:
        """Stop taking input, command neutral, tell systemd and the pilot (idempotent)."""
        self._accepting = False
        for _ in range(_NEUTRAL_REPEATS):
            self.control.neutral_now(final=True)
        if not self._stopping:
            self._stopping = True
            self.notifier.stopping()
            self._say("Thrust allocator stopping: thrusters neutral", mavlink2.MAV_SEVERITY_NOTICE)

    async def _guard(self, name: str, coro: Callable[[], Awaitable[None]]) -> None:
        try:
            await coro()
        except (asyncio.CancelledError, _StopRequested):
            raise
        except BaseException:
            _log.exception("task %s crashed: neutral thrust, shutting down", name)
            self._begin_shutdown()
            raise

    def _tasks(self) -> dict[str, Callable[[], Awaitable[None]]]:
        tasks: dict[str, Callable[[], Awaitable[None]]] = {
            "output": self._output_loop,
            "preflight": self.link.preflight.run,
            "heartbeat": self._heartbeat_loop,
            "telemetry": self._telemetry_loop,
            "live": lambda: live_loop(self),
            "dives": lambda: dive_loop(self),
            "status": self._status_loop,
            "rebuild": lambda: rebuild_loop(
                self.control, lambda text: self._say(text, mavlink2.MAV_SEVERITY_ERROR)),
            "stop": self._stop_waiter,
        }
        if self._mqtt is not None:
            link = self._mqtt
            tasks["mqtt"] = lambda: link.run(self._mqtt_stop)
        return tasks

    async def _open_links(self) -> None:
        links = self.config.links
        common: dict[str, Any] = {
            "source_system": self.system_id,
            "source_component": self.component_id,
            "signing": self.signing,
            "clock": self.clock,
            "network": self.network,
        }
        if links.gcs == links.autopilot:
            # one socket serves both (e.g. behind mavlink-router): a second bind would fail;
            # the sender's ids tell the autopilot from the ground station
            shared = await MavlinkEndpoint.open(
                links.gcs, name="gcs", on_message=self._on_shared, **common
            )
            self.gcs = self.autopilot = shared
            self.link.attach(shared, shared=True)
        else:
            self.gcs = await MavlinkEndpoint.open(
                links.gcs, name="gcs", on_message=self._on_gcs, **common
            )
            self.autopilot = await MavlinkEndpoint.open(
                links.autopilot, name="autopilot", on_message=self._on_autopilot, **common
            )
            self.link.attach(self.autopilot, shared=False)
        self.control.attach_autopilot(self.autopilot)
        self.params.attach(self.gcs)

    async def run(self) -> None:
        """Open the links, serve until stopped; always ends in neutral with links closed.

        Raises:
            ServiceError: a link cannot be opened.
            BaseException: whatever crashed a task (after neutral was commanded).
        """
        # the handlers stay until the links are closed: a second signal never cuts clean-up short
        with StopSignals(asyncio.get_running_loop(), self._on_stop_signal):
            await self._serve()

    async def _serve(self) -> None:
        try:
            try:
                await self._open_links()
            except Exception as exc:
                raise ServiceError(f"cannot open MAVLink links: {exc}") from exc
            # everything built so far lives as long as the process: keep the cyclic collector
            # from walking it again and again (its pauses would land on the hot path)
            gc.collect()
            gc.freeze()
            # the file is written by a thread: a PARAM_SET burst must not hold up the thrust path
            if (saver := self.registry.persist_in_background()) is not None:
                saver.subscribe(self.params.on_saved)
            self._accepting = True
            self.control.start_clock()
            write_daemon_status(self, self._rl)
            self.notifier.ready(f"gcs {self.config.links.gcs}, {self.control.output.mode.value}")
            assert self.gcs is not None
            _log.info(
                "ready: version %s, gcs %s (bound %s:%d), autopilot %s, output %s at %.0f Hz, %s",
                version(),
                self.config.links.gcs,
                *self.gcs.local_address,
                self.config.links.autopilot,
                self.control.output.mode.value,
                1.0 / self.control.period_s,
                "armed" if self.control.arming.armed else "disarmed",
            )
            for text in self.warnings:
                _log.warning("%s", text)
            try:
                async with asyncio.TaskGroup() as group:
                    for name, coro in self._tasks().items():
                        task = group.create_task(self._guard(name, coro), name=name)
                        if name == "mqtt":
                            self._mqtt_task = task
            except* _StopRequested:
                _log.info("stop requested")
        finally:
            self._begin_shutdown()
            self.params.close()
            if not self.registry.stop_background(_PARAM_FLUSH_TIMEOUT_S):
                _log.error("parameter file write still running at exit")
            write_daemon_status(self, self._rl)
            log_counters(self.status())
            for endpoint in (self.gcs, self.autopilot):
                if endpoint is not None:
                    endpoint.close()
            self.notifier.close()
            _log.info("stopped")
