"""The simulated autopilot: a MAVLink endpoint in front of a :class:`Simulation`.

It listens on one UDP endpoint (``udpin:HOST:PORT``; replies go to every peer that sent a valid
frame) and impersonates component 1 of an ArduSub or PX4 submarine.

ArduSub flavour (:mod:`simulator.ardusub`): as strict as ArduSub. RC_CHANNELS_OVERRIDE and
MANUAL_CONTROL only from ``MAV_GCS_SYSID``; outputs by ``SERVOn_FUNCTION`` (Motor1..6 by
default: ArduSub's own mixer); DO_SET_SERVO refused on Motor outputs with ArduSub's
STATUSTEXT; DO_SET_ACTUATOR UNSUPPORTED; PREFLIGHT_REBOOT_SHUTDOWN reboots it; the parameter
protocol (:mod:`simulator.param_protocol`) and MAVLink FTP (:mod:`simulator.ftp`) are served;
our ``rovalloc.lua`` script is modelled when installed and enabled. Parameters start from
ArduSub's defaults, then the sim config's ``autopilot.params``, then ``options.params``.

PX4 flavour (:mod:`simulator.lenient`): every thruster command is taken as it comes
(RC_CHANNELS_OVERRIDE, DO_SET_SERVO, DO_SET_ACTUATOR), each output holds its command until
the override timeout, and disarmed every thruster is at neutral.

Both: COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM (param1 1 arm, 0 disarm, else DENIED). Every
COMMAND_LONG addressed to us gets a COMMAND_ACK. Malformed input is counted, never raised.

Timing. Real time (default): every output period (1 / telemetry rate, in simulation time)
the simulation advances by that period in fixed RK4 steps and publishes ATTITUDE,
LOCAL_POSITION_NED, SERVO_OUTPUT_RAW and TAU_B; the wall-clock pace is the period divided by
``speed``. Lockstep (:mod:`simulator.lockstep`): the simulation never advances on its own.
Each accepted thruster command message (one RC_CHANNELS_OVERRIDE or MANUAL_CONTROL that
ArduSub or the script took, one accepted DO_SET_SERVO or DO_SET_ACTUATOR) is applied at the
current simulation time, then the simulation advances by one output period (one for the
commands that waited at the socket together) and publishes the telemetry once (after the
COMMAND_ACK, for commands). Other messages do not advance it. HEARTBEAT: 1 Hz of wall-clock
time in both modes. TIMESYNC, as ArduPilot's ``GCS_MAVLINK::handle_timesync``
(GCS_Common.cpp): a request (``tc1`` 0) is answered at once, ``tc1`` the simulation time (ns).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from mavlink_bridge import (
    MAV_CMD_DO_SET_ACTUATOR,
    MavlinkEndpoint,
    MemoryNetwork,
    Peer,
    RateLimitedLog,
    command_ack,
    mavlink2,
)
from mavlink_bridge.counters import Counters
from simulator.ardusub import SCRIPT_VERSION, ArduSubVehicle, RcReceiver
from simulator.ardusub_setup import ArduSubParts, build_ardusub
from simulator.config import SimConfig
from simulator.lenient import LenientCommands
from simulator.lockstep import Lockstep
from simulator.simulation import Simulation
from simulator.status_line import status_line
from simulator.streams import StreamSchedule, stream_message
from simulator.telemetry import (
    Flavour,
    autopilot_heartbeat,
    local_position_ned,
    servo_output_raw,
    tau_b_array,
    timesync_reply,
)

__all__ = ["EXTERNAL_FORCE_NAME", "AutopilotCounters", "AutopilotOptions", "SimAutopilot"]

_log = logging.getLogger(__name__)

_BEHIND_RESYNC_S = 1.0  # a loaded machine may fall behind; beyond this we stop catching up
_ACCEPTED = int(mavlink2.MAV_RESULT_ACCEPTED)
_UNSUPPORTED = int(mavlink2.MAV_RESULT_UNSUPPORTED)
_REBOOT = int(mavlink2.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN)
_SET_MESSAGE_INTERVAL = int(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL)
EXTERNAL_FORCE_NAME = "EXT_F"
_PARAM_KINDS = ("PARAM_REQUEST_READ", "PARAM_REQUEST_LIST", "PARAM_SET")


@dataclass(frozen=True)
class AutopilotOptions:
    """How the simulated autopilot presents itself and keeps time.

    The ArduSub-flavour fields left None take the sim config's ``autopilot`` section.
    """

    listen: str
    flavour: Flavour = Flavour.ARDUPILOT
    system_id: int = 1  # ArduSub: MAV_SYSID's default (a MAV_SYSID parameter wins)
    component_id: int = 1
    start_armed: bool = True
    lockstep: bool = False
    speed: float = 1.0
    telemetry_rate_hz: float | None = None  # None: the config's timing.telemetry_rate_hz
    # PX4: the command timeout (None: the config's timing.override_timeout_s);
    # ArduSub: RC_OVERRIDE_TIME's starting value (None: ArduSub's 3 s, or a parameter's)
    override_timeout_s: float | None = None
    heartbeat_interval_s: float = 1.0
    rc_first_channel: int = 9  # PX4 flavour: RC channel that drives output channel 1
    params: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    rc_receiver: RcReceiver | None = None
    script_installed: bool | None = None  # rovalloc.lua in the scripts folder at start
    ftp_root: Path | None = None  # a directory for MAVLink FTP; None: in memory (or config's)
    legacy_id_names: bool = False  # SYSID_THISMAV/SYSID_MYGCS instead of MAV_SYSID/MAV_GCS_SYSID
    script_version: float = SCRIPT_VERSION


@dataclass
class AutopilotCounters(Counters):
    """What the autopilot received (plain ints; ``as_dict()`` for a snapshot)."""

    rc_overrides: int = 0  # taken (ArduSub: by ArduSub or the script)
    manual_controls: int = 0
    servo_commands: int = 0
    actuator_commands: int = 0
    arm_commands: int = 0
    rejected: int = 0  # refused commands and frames (DENIED, FAILED, out of range)
    unsupported: int = 0
    not_for_us: int = 0
    ignored: int = 0  # ArduSub: frames from senders it does not listen to
    reboots: int = 0
    lockstep_steps: int = 0


class SimAutopilot:
    """The loopback vehicle: :meth:`open` it, drive it with :meth:`run`, end with :meth:`close`."""

    def __init__(self, config: SimConfig, options: AutopilotOptions) -> None:
        """No I/O here; see :meth:`open`.

        Raises:
            ValueError: a bad speed, or a parameter the ArduSub flavour does not know.
        """
        if not (math.isfinite(options.speed) and options.speed > 0.0):
            raise ValueError(f"speed must be > 0, got {options.speed!r}")
        self.config = config
        self.options = options
        self.counters = AutopilotCounters()
        self.endpoint: MavlinkEndpoint | None = None
        self._rl = RateLimitedLog(_log)
        self.ardusub_parts: ArduSubParts | None = None
        self.lenient: LenientCommands | None = None
        self.system_id = options.system_id
        if options.flavour is Flavour.ARDUPILOT:
            parts = build_ardusub(config, options, self._send)
            self.ardusub_parts = parts
            self.system_id = parts.vehicle.system_id
            self.simulation = Simulation(config, outputs=parts.vehicle)
        else:
            self.simulation = Simulation(config, armed=options.start_armed,
                                         override_timeout_s=options.override_timeout_s)
            v = config.vehicle
            self.lenient = LenientCommands(
                self.simulation.commands, (v.pwm_min_us, v.pwm_neutral_us, v.pwm_max_us),
                options.rc_first_channel)
        rate_hz = options.telemetry_rate_hz or config.timing.telemetry_rate_hz
        self.steps_per_output = max(1, round(config.timing.physics_rate_hz / rate_hz))
        self.output_period_s = self.steps_per_output * config.timing.dt_s
        self.streams = StreamSchedule()
        self._lockstep = Lockstep(self._lockstep_step)

    @property
    def ardusub(self) -> ArduSubVehicle:
        """The ArduSub model (ArduSub flavour only)."""
        assert self.ardusub_parts is not None, "not the ArduSub flavour"
        return self.ardusub_parts.vehicle

    @classmethod
    async def open(cls, config: SimConfig, options: AutopilotOptions,
                   network: MemoryNetwork | None = None) -> SimAutopilot:
        """Build the autopilot and bind its endpoint (raises BridgeError if it cannot).

        ``network``: listen on an in-memory network instead of UDP (its peers in this loop).
        """
        autopilot = cls(config, options)
        autopilot.endpoint = await MavlinkEndpoint.open(
            options.listen, name="sim", source_system=autopilot.system_id,
            source_component=options.component_id, on_message=autopilot._on_message,
            clock=asyncio.get_running_loop().time, network=network,
        )
        return autopilot

    @property
    def local_address(self) -> Peer:
        """The bound UDP address (the real port when listening on port 0)."""
        assert self.endpoint is not None, "open() first"
        return self.endpoint.local_address

    def close(self) -> None:
        """Close the endpoint (idempotent)."""
        if self.endpoint is not None:
            self.endpoint.close()

    async def __aenter__(self) -> SimAutopilot:
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        self.close()

    # ---------------------------------------------------------------- loops

    async def run(self, stop: asyncio.Event) -> None:
        """Heartbeat, physics (unless lockstep) and status loops until ``stop`` is set."""
        async with asyncio.TaskGroup() as group:
            tasks = [group.create_task(self._heartbeat_loop(stop), name="sim-heartbeat"),
                     group.create_task(self._status_loop(stop), name="sim-status")]
            if not self.options.lockstep:
                tasks.append(group.create_task(self._physics_loop(stop), name="sim-physics"))
            await stop.wait()
            for task in tasks:
                task.cancel()

    def heartbeat(self) -> Any:
        """The HEARTBEAT of the current state."""
        mode = int(self.ardusub.mode) if self.ardusub_parts is not None else None
        return autopilot_heartbeat(self.options.flavour, self.simulation.armed, mode)

    async def _heartbeat_loop(self, stop: asyncio.Event) -> None:
        while not stop.is_set():
            self._send(self.heartbeat())
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), self.options.heartbeat_interval_s)

    async def _physics_loop(self, stop: asyncio.Event) -> None:
        loop = asyncio.get_running_loop()
        period_wall_s = self.output_period_s / self.options.speed
        deadline = loop.time()
        while not stop.is_set():
            self.step_and_publish()
            deadline += period_wall_s
            delay = deadline - loop.time()
            if delay < -_BEHIND_RESYNC_S:
                self._rl.log(logging.WARNING, "behind",
                             "sim: %.1f s behind real time, resynchronising", -delay)
                deadline = loop.time()
                delay = 0.0
            await asyncio.sleep(max(0.0, delay))

    async def _status_loop(self, stop: asyncio.Event) -> None:
        while not stop.is_set():
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), self.config.timing.status_interval_s)
            _log.info("%s", self.status_line())

    def status_line(self) -> str:
        """One line: time, arming, speed, heading, depth, thrusts, what was received."""
        return status_line(self)

    def button_presses(self) -> dict[str, int]:
        """ArduSub flavour: joystick button presses by function name (e.g. ``arm``)."""
        return {} if self.ardusub_parts is None else self.ardusub.button_presses()

    def step_and_publish(self) -> None:
        """Advance one output period and publish the telemetry of the new state."""
        sim = self.simulation
        sim.advance(self.steps_per_output)
        state = sim.state()
        self.streams.publish(state.time_s,
                            lambda mid: self._send(stream_message(mid, sim, state)))
        self._send(local_position_ned(sim, state))
        self._send(servo_output_raw(sim, state))
        self._send(tau_b_array(state))

    def _on_debug_vect(self, msg: Any) -> None:
        # Test hook, not ArduSub: DEBUG_VECT "EXT_F" sets a constant external force (N, NED).
        if msg.name.rstrip("\x00") == EXTERNAL_FORCE_NAME:
            self.simulation.set_external_force_ned(msg.x, msg.y, msg.z)

    def _send(self, msg: Any) -> None:
        if self.endpoint is not None:
            self.endpoint.send(msg)

    # ---------------------------------------------------------------- input

    def _for_us(self, target_system: int, target_component: int) -> bool:
        return target_system in (0, self.system_id) and target_component in (
            0, self.options.component_id)

    def _on_message(self, msg: Any, peer: Peer, endpoint: MavlinkEndpoint) -> None:
        kind = msg.get_type()
        now = self.simulation.time_s
        parts = self.ardusub_parts
        if kind == "COMMAND_LONG":
            self._handle_command_long(msg, peer)
        elif parts is None:
            if kind == "RC_CHANNELS_OVERRIDE":
                self._lenient_rc_override(msg, peer, now)
        elif kind == "RC_CHANNELS_OVERRIDE":
            # ArduPilot's routing handles locally only what is addressed to us or to all
            # (MAVLink_routing::check_and_forward); the handler itself ignores the targets
            if self._for_us(msg.target_system, msg.target_component):
                self._took(parts.vehicle.handle_rc_override(msg, now), "rc_overrides")
            else:
                self.counters.not_for_us += 1
        elif kind == "MANUAL_CONTROL":
            self._took(parts.vehicle.handle_manual_control(msg, now), "manual_controls")
        elif kind in _PARAM_KINDS:
            if self._for_us(msg.target_system, msg.target_component):
                parts.param_server.handle(msg)
            else:
                self.counters.not_for_us += 1
        elif kind == "FILE_TRANSFER_PROTOCOL":
            self._handle_ftp(msg)
        if kind == "DEBUG_VECT":
            self._on_debug_vect(msg)
        elif kind == "TIMESYNC" and msg.tc1 == 0:
            self._send(timesync_reply(msg.ts1, now))

    def _took(self, taken: bool, counter: str) -> None:
        if taken:
            setattr(self.counters, counter, getattr(self.counters, counter) + 1)
            self._after_command()
        else:
            self.counters.ignored += 1

    def _handle_ftp(self, msg: Any) -> None:
        assert self.ardusub_parts is not None
        if not self._for_us(msg.target_system, msg.target_component):
            self.counters.not_for_us += 1
            return
        for reply in self.ardusub_parts.ftp.handle(bytes(msg.payload)):
            self._send(mavlink2.MAVLink_file_transfer_protocol_message(
                0, msg.get_srcSystem(), msg.get_srcComponent(), list(reply)))

    def _after_command(self) -> None:
        if self.options.lockstep:
            self._lockstep.taken()

    def _lockstep_step(self) -> None:
        self.counters.lockstep_steps += 1
        self.step_and_publish()

    def _lenient_rc_override(self, msg: Any, peer: Peer, now: float) -> None:
        assert self.lenient is not None
        if msg.target_system != self.system_id or msg.target_component not in (
                0, self.options.component_id):
            self.counters.not_for_us += 1
            return
        if self.lenient.rc_override(msg, peer, now):
            self.counters.rc_overrides += 1
            self._after_command()
        else:
            self.counters.rejected += 1

    def _handle_command_long(self, msg: Any, peer: Peer) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            self.counters.not_for_us += 1
            return
        command = int(msg.command)
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                  msg.param7)
        now = self.simulation.time_s
        reboot = False
        if command == mavlink2.MAV_CMD_DO_SET_SERVO:
            if self.lenient is not None:
                result = self.lenient.set_servo(params, now)
            else:
                result = self.ardusub.do_set_servo(params[0], params[1], now)
            self.counters.servo_commands += result == _ACCEPTED
        elif command == MAV_CMD_DO_SET_ACTUATOR and self.lenient is not None:
            result = self.lenient.set_actuator(params, now)
            self.counters.actuator_commands += result == _ACCEPTED
        elif command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            result = self._arm_disarm(params[0])
        elif command == _SET_MESSAGE_INTERVAL:
            result = self.streams.set_interval(params[0], params[1])
        elif command == _REBOOT and self.ardusub_parts is not None:
            result = self.ardusub.reboot_result(params[0])
            reboot = result == _ACCEPTED
        else:  # ArduPilot's C++ answers DO_SET_ACTUATOR so too
            result = _UNSUPPORTED
            self.counters.unsupported += 1
        if result not in (_ACCEPTED, _UNSUPPORTED):
            self.counters.rejected += 1
            self._rl.log(logging.WARNING, f"cmd{command}", "sim: COMMAND_LONG %d from %s:%d "
                         "refused (result %d): %s", command, peer[0], peer[1], result, params)
        self._send(command_ack(command, result, target_system=msg.get_srcSystem(),
                               target_component=msg.get_srcComponent()))
        if reboot:
            self.counters.reboots += 1
            self.ardusub.reboot(now)
            self.streams.reset()
        elif result == _ACCEPTED and command in (mavlink2.MAV_CMD_DO_SET_SERVO,
                                                 MAV_CMD_DO_SET_ACTUATOR):
            self._after_command()

    def _arm_disarm(self, param1: float) -> int:
        if param1 not in (0.0, 1.0):
            return int(mavlink2.MAV_RESULT_DENIED)
        self.counters.arm_commands += 1
        armed = param1 == 1.0
        if self.ardusub_parts is not None:
            self.ardusub.set_armed(armed)
            return _ACCEPTED
        if armed != self.simulation.armed:
            _log.info("sim: %s", "armed" if armed else "disarmed")
        self.simulation.armed = armed
        if not armed:
            self.simulation.commands.clear()
        return _ACCEPTED
