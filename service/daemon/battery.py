"""The supply voltage the thruster curve is read at: the battery's, as the autopilot measures it.

A T200 gives +51.4 / −39.9 N at 16 V but +36.4 / −28.6 N at 12 V (Blue Robotics' T200 data,
``config/t200-performance-10-20V.csv``), and a BlueROV2 battery runs from about 16.8 V down to
13 V in a dive: PWM computed for a fixed voltage is wrong by up to 30 % by the end, and as the
thrusters' limits shrink the attainable set does too. With ``BATT_FOLLOW`` = 1 the daemon reads
the curve at the battery's voltage instead.

Input: the autopilot's SYS_STATUS ``voltage_battery`` (mV; UINT16_MAX = unknown, and ArduPilot
sends 0 without a battery monitor) and BATTERY_STATUS id 0, whose total is the sum of the cells
in ``voltages`` (UINT16_MAX = no cell) and ``voltages_ext`` (0 = no cell) as the MAVLink spec
defines it (ArduPilot without cell monitoring puts the total in cell 0). Only the peer the daemon
treats as the autopilot is heard (the daemon routes by sender ids). The sample is dated by its
reception.

`VoltageFilter`: a first-order low-pass (time constant ``battery.filter_tau_s``) of the samples
that are plausible: finite, inside the thrust table's voltage range, and within
``battery.max_jump_v`` of the filtered value. A jump that persists (`JUMP_CONFIRM` samples in a
row that agree with each other) is a new level and re-seeds the filter. No accepted sample for
``BATT_STALE`` s: stale.

`BatteryFollower` decides the voltage in use: ``SUPPLY_V`` when not following (source
``config``) or when the measurement is stale or absent (``fallback``), else the filtered
voltage (``telemetry``), which changes only when the filter moves more than ``BATT_THRESH``
from the voltage in use (each change is an allocator rebuild, off the hot path:
`service.daemon.rebuild`). Each rejection is counted (`BatteryCounters`) and logged at most
every 10 s.
"""

from __future__ import annotations

import enum
import logging
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from mavlink_bridge import Clock, mavlink2
from mavlink_bridge.counters import Counters
from mavlink_bridge.ratelimit import RateLimitedLog

__all__ = ["BATTERY_INPUTS", "JUMP_CONFIRM", "VOLTAGE_STEP_V", "BatteryCounters",
           "BatteryFollower", "FollowSettings", "Sample", "SupplySource", "VoltageFilter",
           "battery_status_v", "sys_status_v"]

_log = logging.getLogger(__name__)
_UNKNOWN_MV = 0xFFFF
#: Messages of the autopilot this module reads.
BATTERY_INPUTS = frozenset(("SYS_STATUS", "BATTERY_STATUS"))
#: Persistent jump: this many samples in a row beyond max_jump_v, agreeing, re-seed the filter.
JUMP_CONFIRM = 3
#: The voltage in use is a multiple of this (V): the curve cache (`ThrusterCurve.at_voltage`)
#: stays small however long the dive, at ≤ 0.025 V (≈ 0.3 % thrust) of rounding.
VOLTAGE_STEP_V = 0.05
_SYS_STATUS_ID = 1
_SYS_STATUS_INTERVAL_US = 500_000  # ArduSub's EXT_STAT default, 2 Hz
_SET_MESSAGE_INTERVAL = int(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL)
_WARNING = mavlink2.MAV_SEVERITY_WARNING
_INFO = mavlink2.MAV_SEVERITY_INFO


def sys_status_v(msg: Any) -> float | None:
    """SYS_STATUS ``voltage_battery`` in V; None when the autopilot does not know it."""
    mv = msg.voltage_battery
    return None if mv in (0, _UNKNOWN_MV) else mv / 1000.0


def battery_status_v(msg: Any) -> float | None:
    """BATTERY_STATUS total voltage in V (sum of the cells given); None when none is given."""
    cells = [mv for mv in msg.voltages if mv != _UNKNOWN_MV]
    cells += [mv for mv in (getattr(msg, "voltages_ext", None) or ()) if mv not in (0, _UNKNOWN_MV)]
    return sum(cells) / 1000.0 if cells and sum(cells) > 0 else None


class SupplySource(enum.Enum):
    """Where the voltage in use comes from (the code is its NAMED_VALUE_FLOAT ``BATT_SRC``)."""

    CONFIG = "config"  # BATT_FOLLOW 0: SUPPLY_V
    TELEMETRY = "telemetry"  # the autopilot's measurement, filtered
    FALLBACK = "fallback"  # following, but no fresh plausible sample: SUPPLY_V

    @property
    def code(self) -> int:
        """0 config, 1 telemetry, 2 fallback."""
        return list(SupplySource).index(self)


class Sample(enum.Enum):
    """What `VoltageFilter.feed` did with one sample."""

    ACCEPTED = "accepted"
    IMPLAUSIBLE = "implausible"  # not finite or outside the table's range
    JUMP = "jump"  # too far from the filtered value (not yet a confirmed new level)
    RESEEDED = "reseeded"  # a confirmed jump: the filter starts again at the new level


@dataclass
class BatteryCounters(Counters):
    """What became of the autopilot's battery telemetry."""

    sys_status: int = 0  # SYS_STATUS heard from the autopilot
    battery_status: int = 0  # BATTERY_STATUS id 0 heard
    other_battery: int = 0  # BATTERY_STATUS of another battery id: not used
    unknown: int = 0  # a message without a voltage (UINT16_MAX, or 0: no battery monitor)
    accepted: int = 0
    implausible: int = 0  # not finite or outside the thrust table's range: ignored
    jumps: int = 0  # a sudden jump from the filtered value: ignored
    reseeds: int = 0  # a jump that persisted: taken as the new level
    stale: int = 0  # telemetry went stale: back to SUPPLY_V
    voltage_changes: int = 0  # a new voltage (or source) went into use


@dataclass(frozen=True)
class FollowSettings:
    """The follower's settings (``battery`` config section and ``BATT_*`` parameters)."""

    follow: bool = True
    threshold_v: float = 0.2
    stale_s: float = 5.0
    filter_tau_s: float = 2.0
    max_jump_v: float = 1.5

    @classmethod
    def of(cls, values: Mapping[str, float], filter_tau_s: float,
           max_jump_v: float) -> FollowSettings:
        """From the parameters in force (``BATT_*``) and the section's fixed keys."""
        return cls(values["BATT_FOLLOW"] >= 0.5, values["BATT_THRESH"], values["BATT_STALE"],
                   filter_tau_s, max_jump_v)


class VoltageFilter:
    """First-order low-pass of plausible voltage samples, with jump rejection (no I/O)."""

    def __init__(self, range_v: tuple[float, float], settings: FollowSettings) -> None:
        self.range_v = range_v
        self.settings = settings
        self.value_v: float | None = None  # filtered, None before the first sample
        self.last_s = -math.inf  # reception of the last accepted sample
        self._jumps: list[float] = []

    def feed(self, voltage_v: float, t_s: float) -> Sample:
        """Take one sample received at ``t_s`` (monotonic s)."""
        lo, hi = self.range_v
        if not (math.isfinite(voltage_v) and lo <= voltage_v <= hi):
            return Sample.IMPLAUSIBLE
        s = self.settings
        if self.value_v is None or not self.fresh(t_s):
            self._seed(voltage_v, t_s)  # first, or after a silence: nothing to filter against
            return Sample.ACCEPTED
        if abs(voltage_v - self.value_v) > s.max_jump_v:
            self._jumps.append(voltage_v)
            if len(self._jumps) < JUMP_CONFIRM:
                return Sample.JUMP
            if max(self._jumps) - min(self._jumps) > s.max_jump_v:
                self._jumps = self._jumps[1:]
                return Sample.JUMP
            self._seed(sum(self._jumps) / len(self._jumps), t_s)
            return Sample.RESEEDED
        self._jumps = []
        alpha = 1.0 - math.exp(-max(0.0, t_s - self.last_s) / s.filter_tau_s)
        self.value_v += alpha * (voltage_v - self.value_v)
        self.last_s = t_s
        return Sample.ACCEPTED

    def _seed(self, voltage_v: float, t_s: float) -> None:
        self.value_v, self.last_s, self._jumps = voltage_v, t_s, []

    def fresh(self, now_s: float) -> bool:
        """An accepted sample came within the stale timeout."""
        return now_s - self.last_s <= self.settings.stale_s

    def current(self, now_s: float) -> float | None:
        """The filtered voltage, None when there is none or it is stale."""
        return self.value_v if self.fresh(now_s) else None


class BatteryFollower:
    """Samples in, the voltage the allocator should be built at out.

    ``wake`` is called when the voltage in use should change (the rebuild loop then asks
    `select` and, once the new allocator is in, `commit`); ``notify(severity, text)`` tells the
    pilot (STATUSTEXT) when following starts and when it falls back; ``clock`` (s) dates the
    telemetry and the status (samples are dated by their reception, on the same clock).
    """

    def __init__(self, settings: FollowSettings, range_v: tuple[float, float], supply_v: float,
                 wake: Callable[[], None], notify: Callable[[int, str], None], *,
                 clock: Clock = time.monotonic) -> None:
        self.clock = clock
        self.settings = settings
        self.filter = VoltageFilter(range_v, settings)
        self.counters = BatteryCounters()
        self.in_use_v = supply_v
        self.source = SupplySource.FALLBACK if settings.follow else SupplySource.CONFIG
        self.wake = wake
        self.notify = notify
        self._rl = RateLimitedLog(_log, 10.0)

    def configure(self, settings: FollowSettings) -> None:
        """New settings (a ``BATT_*`` parameter changed); the filter keeps its value."""
        self.settings = self.filter.settings = settings
        self.wake()

    # ------------------------------------------------------------------ samples
    def on_autopilot(self, msg: Any, rx_s: float) -> None:
        """One SYS_STATUS or BATTERY_STATUS of the autopilot, received at ``rx_s``."""
        c = self.counters
        if msg.get_type() == "SYS_STATUS":
            c.sys_status += 1
            voltage_v = sys_status_v(msg)
        elif msg.id != 0:
            c.other_battery += 1
            return
        else:
            c.battery_status += 1
            voltage_v = battery_status_v(msg)
        if voltage_v is None:
            c.unknown += 1
            return
        verdict = self.filter.feed(voltage_v, rx_s)
        if verdict is Sample.IMPLAUSIBLE:
            c.implausible += 1
            lo, hi = self.filter.range_v
            self._rl.log(logging.WARNING, "implausible", "battery voltage %.3f V from the "
                         "autopilot ignored: outside the thrust table's %g-%g V", voltage_v, lo, hi)
            return
        if verdict is Sample.JUMP:
            c.jumps += 1
            self._rl.log(logging.WARNING, "jump", "battery voltage %.3f V ignored: a jump from "
                         "%.3f V", voltage_v, self.filter.value_v)
            return
        c.accepted += 1
        if verdict is Sample.RESEEDED:
            c.reseeds += 1
            self._rl.log(logging.WARNING, "reseed", "battery voltage now %.3f V (the jump "
                         "persisted)", self.filter.value_v)
        if self.due(rx_s):
            self.wake()

    # ------------------------------------------------------------------ the choice
    def _target(self, now_s: float) -> tuple[SupplySource, float | None]:
        """The source and voltage wanted now (None: SUPPLY_V)."""
        if not self.settings.follow:
            return SupplySource.CONFIG, None
        measured_v = self.filter.current(now_s)
        if measured_v is None:
            return SupplySource.FALLBACK, None
        if (self.source is SupplySource.TELEMETRY
                and abs(measured_v - self.in_use_v) <= self.settings.threshold_v):
            return SupplySource.TELEMETRY, self.in_use_v
        lo, hi = self.filter.range_v
        stepped_v = round(measured_v / VOLTAGE_STEP_V) * VOLTAGE_STEP_V
        return SupplySource.TELEMETRY, min(hi, max(lo, round(stepped_v, 3)))

    def due(self, now_s: float) -> bool:
        """Whether the voltage in use should change now (SUPPLY_V changes aside)."""
        source, voltage_v = self._target(now_s)
        return source is not self.source or (voltage_v is not None and voltage_v != self.in_use_v)

    def select(self, supply_v: float, now_s: float) -> tuple[float, SupplySource]:
        """The voltage to build the allocator at, given the ``SUPPLY_V`` in force."""
        source, voltage_v = self._target(now_s)
        return (supply_v if voltage_v is None else voltage_v), source

    def commit(self, voltage_v: float, source: SupplySource) -> None:
        """The allocator built at ``voltage_v`` is in use."""
        if voltage_v == self.in_use_v and source is self.source:
            return
        old = self.source
        self.in_use_v, self.source = voltage_v, source
        self.counters.voltage_changes += 1
        if source is old:
            _log.info("thruster curve now at %.2f V (%s)", voltage_v, source.value)
            return
        if old is SupplySource.TELEMETRY and source is SupplySource.FALLBACK:
            self.counters.stale += 1
            _log.warning("battery voltage stale for %g s: thruster curve at SUPPLY_V %.2f V",
                         self.settings.stale_s, voltage_v)
            self.notify(_WARNING, f"Battery voltage lost: curve at {voltage_v:.1f} V")
        else:
            _log.info("thruster curve at %.2f V from %s", voltage_v, source.value)
            if source is SupplySource.TELEMETRY:
                self.notify(_INFO, f"Thrust follows battery: {voltage_v:.1f} V")

    # ------------------------------------------------------------------ outputs
    def stream_request(self, target_system: int, target_component: int) -> Any:
        """MAV_CMD_SET_MESSAGE_INTERVAL for SYS_STATUS at ArduSub's default 2 Hz (the port's
        EXT_STAT rate may be 0)."""
        return mavlink2.MAVLink_command_long_message(
            target_system, target_component, _SET_MESSAGE_INTERVAL, 0, float(_SYS_STATUS_ID),
            float(_SYS_STATUS_INTERVAL_US), 0.0, 0.0, 0.0, 0.0, 0.0)

    def telemetry(self) -> list[Any]:
        """NAMED_VALUE_FLOAT ``BATT_V`` (in use, V), ``BATT_SRC`` (`SupplySource.code`) and,
        when fresh, ``BATT_MEAS`` (the filtered measurement, V)."""
        now_s = self.clock()
        t_ms = round(now_s * 1000.0) & 0xFFFFFFFF
        out = [mavlink2.MAVLink_named_value_float_message(t_ms, b"BATT_V", float(self.in_use_v)),
               mavlink2.MAVLink_named_value_float_message(t_ms, b"BATT_SRC",
                                                          float(self.source.code))]
        measured_v = self.filter.current(now_s)
        if measured_v is not None:
            out.append(mavlink2.MAVLink_named_value_float_message(t_ms, b"BATT_MEAS", measured_v))
        return out

    def status(self) -> dict[str, Any]:
        """The status file's (and MQTT telemetry's) ``supply`` field."""
        now_s = self.clock()
        value_v = self.filter.value_v
        return {
            "voltage_v": self.in_use_v,
            "source": self.source.value,
            "follow": self.settings.follow,
            "measured_v": value_v,
            "measured_age_s": None if value_v is None else now_s - self.filter.last_s,
            **self.counters.as_dict(),
        }
