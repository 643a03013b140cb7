"""The simulated autopilot: a MAVLink endpoint in front of a :class:`Simulation`.

It listens on one UDP endpoint (``udpin:HOST:PORT``; replies go to every peer that sent a valid
frame), impersonates component 1 of an ArduSub or PX4 submarine, and accepts:

- RC_CHANNELS_OVERRIDE addressed to it, passed through to the outputs the way ArduSub does with
  SERVOn_FUNCTION = RCIN(n + first - 1): RC channel ``first + k - 1`` drives output channel k (a
  thruster's ``channel`` in the vehicle file). ``rc_first_channel`` is 9 by default, matching the
  daemon's default RC channels 9–14; 1 makes RC channel k drive output k. RC channels below it are
  the pilot's own inputs on a real ArduSub and drive no thruster here. UINT16_MAX (channels 1–8)
  or 0/UINT16_MAX (9–18) mean "ignore"; 0 (1–8) or UINT16_MAX-1 (9–18) release the channel. A
  value outside the vehicle's PWM range rejects the whole message (counted, logged, nothing
  applied).
- COMMAND_LONG MAV_CMD_DO_SET_SERVO: param1 = output channel 1..16, param2 = PWM (µs).
- COMMAND_LONG MAV_CMD_DO_SET_ACTUATOR: param1..6 = normalised commands in [-1, 1] (NaN = leave
  unchanged) for actuators 6·index+1 .. 6·index+6, param7 = index; actuator k drives output
  channel k at PWM = neutral + c·half-range.
- COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM: param1 = 1 arm, 0 disarm.
Every COMMAND_LONG addressed to it gets a COMMAND_ACK: ACCEPTED, DENIED (a value out of range,
nothing applied) or UNSUPPORTED. Malformed input is counted and logged, never raised.

Each channel falls back to neutral when it has not been commanded for the override timeout
(simulation time). Disarmed, every thruster is at neutral.

Timing. Real time (default): every output period (1 / telemetry rate, in simulation time)
the simulation advances by that period in fixed RK4 steps and publishes ATTITUDE,
LOCAL_POSITION_NED, SERVO_OUTPUT_RAW and TAU_B; the wall-clock pace is the period divided by
``speed``. Lockstep: the simulation never advances on its own. Each accepted thruster command
message (one RC_CHANNELS_OVERRIDE, one DO_SET_SERVO, or one DO_SET_ACTUATOR) is applied at the
current simulation time, then the simulation advances by exactly one output period and publishes
the telemetry once (after the COMMAND_ACK, for commands). Arm/disarm, rejected and ignored
messages do not advance it. HEARTBEAT is sent at 1 Hz of wall-clock time in both modes.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

from mavlink_bridge import (
    MAV_CMD_DO_SET_ACTUATOR,
    RC_IGNORE_HIGH,
    RC_IGNORE_LOW,
    RC_RELEASE_HIGH,
    RC_RELEASE_LOW,
    MavlinkEndpoint,
    Peer,
    command_ack,
    mavlink2,
)
from simulator.commands import MAX_CHANNELS, pwm_from_normalised
from simulator.config import SimConfig
from simulator.simulation import Simulation
from simulator.telemetry import (
    Flavour,
    attitude,
    autopilot_heartbeat,
    local_position_ned,
    servo_output_raw,
    tau_b_array,
)

__all__ = ["AutopilotCounters", "AutopilotOptions", "SimAutopilot"]

_log = logging.getLogger(__name__)

_UINT16_MAX = 0xFFFF
_BEHIND_RESYNC_S = 1.0  # a loaded machine may fall behind; beyond this we stop catching up


@dataclass(frozen=True)
class AutopilotOptions:
    """How the simulated autopilot presents itself and keeps time."""

    listen: str
    flavour: Flavour = Flavour.ARDUPILOT
    system_id: int = 1
    component_id: int = 1
    start_armed: bool = True
    lockstep: bool = False
    speed: float = 1.0
    telemetry_rate_hz: float | None = None  # None: the config's timing.telemetry_rate_hz
    override_timeout_s: float | None = None  # None: the config's timing.override_timeout_s
    heartbeat_interval_s: float = 1.0
    rc_first_channel: int = 9  # RC channel that drives output channel 1 (ArduSub RCIN passthrough)


@dataclass
class AutopilotCounters:
    """What the autopilot received (plain ints; ``as_dict()`` for a snapshot)."""

    rc_overrides: int = 0
    servo_commands: int = 0
    actuator_commands: int = 0
    arm_commands: int = 0
    rejected: int = 0
    unsupported: int = 0
    not_for_us: int = 0
    lockstep_steps: int = 0

    def as_dict(self) -> dict[str, int]:
        """A snapshot."""
        return asdict(self)


class _RateLimited:
    """Log each key at most once per interval; untrusted input must not flood the journal."""

    def __init__(self, interval_s: float = 5.0) -> None:
        self._interval_s = interval_s
        self._last: dict[str, float] = {}

    def warning(self, key: str, fmt: str, *args: object) -> None:
        now = time.monotonic()
        if now - self._last.get(key, -math.inf) >= self._interval_s:
            self._last[key] = now
            _log.warning(fmt, *args)


class SimAutopilot:
    """The loopback vehicle: :meth:`open` it, drive it with :meth:`run`, end with :meth:`close`."""

    def __init__(self, config: SimConfig, options: AutopilotOptions) -> None:
        """No I/O here; see :meth:`open`."""
        if not (math.isfinite(options.speed) and options.speed > 0.0):
            raise ValueError(f"speed must be > 0, got {options.speed!r}")
        self.config = config
        self.options = options
        self.simulation = Simulation(
            config, armed=options.start_armed, override_timeout_s=options.override_timeout_s
        )
        rate_hz = options.telemetry_rate_hz or config.timing.telemetry_rate_hz
        self.steps_per_output = max(1, round(config.timing.physics_rate_hz / rate_hz))
        self.output_period_s = self.steps_per_output * config.timing.dt_s
        self.counters = AutopilotCounters()
        self.endpoint: MavlinkEndpoint | None = None
        self._rl = _RateLimited()
        v = config.vehicle
        self._pwm_min_us, self._pwm_max_us = v.pwm_min_us, v.pwm_max_us
        self._pwm_neutral_us = v.pwm_neutral_us

    @classmethod
    async def open(cls, config: SimConfig, options: AutopilotOptions) -> SimAutopilot:
        """Build the autopilot and bind its endpoint (raises BridgeError if it cannot)."""
        autopilot = cls(config, options)
        autopilot.endpoint = await MavlinkEndpoint.open(
            options.listen, name="sim", source_system=options.system_id,
            source_component=options.component_id, on_message=autopilot._on_message,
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

    async def _heartbeat_loop(self, stop: asyncio.Event) -> None:
        while not stop.is_set():
            self._send(autopilot_heartbeat(self.options.flavour, self.simulation.armed))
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
                self._rl.warning("behind", "sim: %.1f s behind real time, resynchronising",
                                 -delay)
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
        s = self.simulation.state()
        thrust = " ".join(f"{f:+.1f}" for f in s.thrust_n)
        c = self.counters
        return (
            f"sim t={s.time_s:.1f}s {'armed' if s.armed else 'disarmed'} "
            f"speed={s.speed_m_s:.2f}m/s heading={round(s.heading_deg) % 360}deg "
            f"roll={math.degrees(s.eta[3]):.0f}deg pitch={math.degrees(s.eta[4]):.0f}deg "
            f"depth={s.depth_m:.2f}m thrust=[{thrust}]N "
            f"rx rc={c.rc_overrides} servo={c.servo_commands} act={c.actuator_commands} "
            f"rejected={c.rejected}"
        )

    def step_and_publish(self) -> None:
        """Advance one output period and publish the telemetry of the new state."""
        sim = self.simulation
        sim.advance(self.steps_per_output)
        state = sim.state()
        self._send(attitude(state))
        self._send(local_position_ned(sim, state))
        self._send(servo_output_raw(sim, state))
        self._send(tau_b_array(state))

    def _send(self, msg: Any) -> None:
        if self.endpoint is not None:
            self.endpoint.send(msg)

    # ---------------------------------------------------------------- input

    def _for_us(self, target_system: int, target_component: int) -> bool:
        return target_system in (0, self.options.system_id) and target_component in (
            0, self.options.component_id)

    def _on_message(self, msg: Any, peer: Peer, endpoint: MavlinkEndpoint) -> None:
        kind = msg.get_type()
        if kind == "RC_CHANNELS_OVERRIDE":
            if self._handle_rc_override(msg, peer):
                self._after_command()
        elif kind == "COMMAND_LONG":
            self._handle_command_long(msg, peer)

    def _after_command(self) -> None:
        if self.options.lockstep:
            self.counters.lockstep_steps += 1
            self.step_and_publish()

    def _handle_rc_override(self, msg: Any, peer: Peer) -> bool:
        if msg.target_system != self.options.system_id or not self._for_us(
                msg.target_system, msg.target_component):
            self.counters.not_for_us += 1
            return False
        sets: list[tuple[int, int]] = []
        releases: list[int] = []
        for channel in range(1, 19):
            raw = getattr(msg, f"chan{channel}_raw", _UINT16_MAX if channel <= 8 else 0)
            if channel <= 8:
                if raw == RC_IGNORE_LOW:
                    continue
                if raw == RC_RELEASE_LOW:
                    releases.append(channel)
                    continue
            else:
                if raw in (RC_IGNORE_HIGH, _UINT16_MAX):
                    continue
                if raw == RC_RELEASE_HIGH:
                    releases.append(channel)
                    continue
            if not self._pwm_min_us <= raw <= self._pwm_max_us or channel > MAX_CHANNELS:
                self.counters.rejected += 1
                self._rl.warning("rc", "sim: RC_CHANNELS_OVERRIDE from %s:%d rejected: "
                                 "chan%d_raw=%d outside %d..%d µs", peer[0], peer[1], channel,
                                 raw, self._pwm_min_us, self._pwm_max_us)
                return False
            sets.append((channel, int(raw)))
        self.counters.rc_overrides += 1
        now = self.simulation.time_s
        shift = self.options.rc_first_channel - 1
        for channel, pwm in sets:
            if channel > shift:
                self.simulation.commands.set(channel - shift, pwm, now)
        for channel in releases:
            if channel > shift:
                self.simulation.commands.release(channel - shift)
        return True

    def _handle_command_long(self, msg: Any, peer: Peer) -> None:
        if not self._for_us(msg.target_system, msg.target_component):
            self.counters.not_for_us += 1
            return
        command = int(msg.command)
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                  msg.param7)
        applied = False
        if command == mavlink2.MAV_CMD_DO_SET_SERVO:
            result = self._set_servo(params)
            applied = result == mavlink2.MAV_RESULT_ACCEPTED
            self.counters.servo_commands += applied
        elif command == MAV_CMD_DO_SET_ACTUATOR:
            result = self._set_actuator(params)
            applied = result == mavlink2.MAV_RESULT_ACCEPTED
            self.counters.actuator_commands += applied
        elif command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            result = self._arm_disarm(params[0])
        else:
            result = mavlink2.MAV_RESULT_UNSUPPORTED
            self.counters.unsupported += 1
        if result == mavlink2.MAV_RESULT_DENIED:
            self.counters.rejected += 1
            self._rl.warning(f"cmd{command}", "sim: COMMAND_LONG %d from %s:%d denied: %s",
                             command, peer[0], peer[1], params)
        self._send(command_ack(command, result, target_system=msg.get_srcSystem(),
                               target_component=msg.get_srcComponent()))
        if applied:
            self._after_command()

    def _set_servo(self, params: Sequence[float]) -> int:
        channel_f, pwm = params[0], params[1]
        if not (math.isfinite(channel_f) and math.isfinite(pwm)):
            return int(mavlink2.MAV_RESULT_DENIED)
        channel = round(channel_f)
        if (abs(channel_f - channel) > 1e-6 or not 1 <= channel <= MAX_CHANNELS
                or not self._pwm_min_us <= pwm <= self._pwm_max_us):
            return int(mavlink2.MAV_RESULT_DENIED)
        self.simulation.commands.set(channel, pwm, self.simulation.time_s)
        return int(mavlink2.MAV_RESULT_ACCEPTED)

    def _set_actuator(self, params: Sequence[float]) -> int:
        index_f = params[6]
        if not math.isfinite(index_f) or index_f < 0 or abs(index_f - round(index_f)) > 1e-6:
            return int(mavlink2.MAV_RESULT_DENIED)
        first = round(index_f) * 6 + 1
        if first > MAX_CHANNELS:
            return int(mavlink2.MAV_RESULT_DENIED)
        updates: list[tuple[int, float]] = []
        for k, value in enumerate(params[:6]):
            if math.isnan(value):
                continue  # NaN: leave that actuator unchanged (common.xml)
            channel = first + k
            if channel > MAX_CHANNELS:
                return int(mavlink2.MAV_RESULT_DENIED)
            try:
                pwm = pwm_from_normalised(value, self._pwm_neutral_us, self._pwm_min_us,
                                          self._pwm_max_us)
            except ValueError:
                return int(mavlink2.MAV_RESULT_DENIED)
            updates.append((channel, pwm))
        now = self.simulation.time_s
        for channel, pwm in updates:
            self.simulation.commands.set(channel, pwm, now)
        return int(mavlink2.MAV_RESULT_ACCEPTED)

    def _arm_disarm(self, param1: float) -> int:
        if param1 not in (0.0, 1.0):
            return int(mavlink2.MAV_RESULT_DENIED)
        self.counters.arm_commands += 1
        armed = param1 == 1.0
        if armed != self.simulation.armed:
            _log.info("sim: %s", "armed" if armed else "disarmed")
        self.simulation.armed = armed
        if not armed:
            self.simulation.commands.clear()
        return int(mavlink2.MAV_RESULT_ACCEPTED)
