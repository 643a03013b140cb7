"""The assists' telemetry streams at ArduSub's rates, and MAV_CMD_SET_MESSAGE_INTERVAL.

What ArduSub publishes for depth (``docs/assist.md`` §1): SCALED_PRESSURE2 (137) in the
RAW_SENSORS group at 2 Hz, ``press_abs`` (hPa) of the external sensor; GLOBAL_POSITION_INT (33)
in the POSITION group at 3 Hz, ``relative_alt`` (mm, up) = −depth. The battery
(`simulator.battery`): SYS_STATUS (1) in EXTENDED_STATUS at 2 Hz, BATTERY_STATUS (147) in EXTRA3
at 3 Hz (ArduSub's EXT_STAT 2 and EXTRA3 3 defaults, ``docs/assist.md`` §1). ATTITUDE (30) keeps the
simulator's own telemetry rate (every output period) unless an interval is asked for, since the
simulator's other clients read it each period. MAV_CMD_SET_MESSAGE_INTERVAL (511): param1 the
message id, param2 the interval in µs (0: back to the default, −1: off); as on ArduPilot the
intervals are not kept across a reboot. A stream is never faster than the output period.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from mavlink_bridge import mavlink2
from simulator.battery import BATTERY_STATUS_ID, SYS_STATUS_ID, battery_status, sys_status
from simulator.simulation import SimState, Simulation
from simulator.telemetry import attitude

__all__ = ["ATTITUDE_ID", "DEFAULT_INTERVALS_S", "GLOBAL_POSITION_INT_ID", "SCALED_PRESSURE2_ID",
           "SURFACE_HPA", "StreamSchedule", "global_position_int", "scaled_pressure2",
           "stream_message"]

ATTITUDE_ID = 30
GLOBAL_POSITION_INT_ID = 33
SCALED_PRESSURE2_ID = 137
SURFACE_HPA = 1013.25
#: None: every output period (the simulator's telemetry rate).
DEFAULT_INTERVALS_S: dict[int, float | None] = {
    ATTITUDE_ID: None, SCALED_PRESSURE2_ID: 0.5, GLOBAL_POSITION_INT_ID: 1.0 / 3.0,
    SYS_STATUS_ID: 0.5, BATTERY_STATUS_ID: 1.0 / 3.0}
_WATER_TEMP_CDEG = 1500


def scaled_pressure2(state: SimState, rho_kg_m3: float, g_m_s2: float) -> Any:
    """SCALED_PRESSURE2 of an external sensor at CO's depth (no noise: the sim is exact)."""
    press = SURFACE_HPA + rho_kg_m3 * g_m_s2 * state.depth_m / 100.0
    return mavlink2.MAVLink_scaled_pressure2_message(
        round(state.time_s * 1000.0) & 0xFFFFFFFF, press, 0.0, _WATER_TEMP_CDEG)


def global_position_int(state: SimState, vz_down_m_s: float) -> Any:
    """GLOBAL_POSITION_INT with ArduSub's relative_alt (mm, up); no GPS underwater (0, 0)."""
    return mavlink2.MAVLink_global_position_int_message(
        round(state.time_s * 1000.0) & 0xFFFFFFFF, 0, 0, round(-state.depth_m * 1000.0),
        round(-state.depth_m * 1000.0), 0, 0, round(vz_down_m_s * 100.0), 0xFFFF)


def stream_message(msg_id: int, sim: Simulation, state: SimState) -> Any:
    """The message of one scheduled stream for ``state``."""
    if msg_id == ATTITUDE_ID:
        return attitude(state)
    if msg_id == GLOBAL_POSITION_INT_ID:
        return global_position_int(state, float(sim.ned_velocity_m_s()[2]))
    if msg_id == SYS_STATUS_ID:
        return sys_status(sim.thrusters.supply_voltage_v)
    if msg_id == BATTERY_STATUS_ID:
        return battery_status(sim.thrusters.supply_voltage_v)
    body = sim.config.body
    return scaled_pressure2(state, body.rho_kg_m3, body.g_m_s2)


class StreamSchedule:
    """When each stream is next due, in simulation time."""

    def __init__(self) -> None:
        self._interval_s: dict[int, float | None] = dict(DEFAULT_INTERVALS_S)
        self._off: set[int] = set()
        self._due_s: dict[int, float] = {}

    def reset(self) -> None:
        """Back to the defaults (a reboot)."""
        self.__init__()  # type: ignore[misc]

    def set_interval(self, msg_id: float, interval_us: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL's result for (param1, param2)."""
        mid = int(msg_id)
        if mid != msg_id or mid not in DEFAULT_INTERVALS_S or interval_us != interval_us:
            return int(mavlink2.MAV_RESULT_DENIED)
        self._due_s.pop(mid, None)
        if interval_us < 0:
            self._off.add(mid)
        else:
            self._off.discard(mid)
            self._interval_s[mid] = (DEFAULT_INTERVALS_S[mid] if interval_us == 0
                                     else interval_us * 1e-6)
        return int(mavlink2.MAV_RESULT_ACCEPTED)

    def publish(self, time_s: float, send: Callable[[int], None]) -> None:
        """Call ``send(msg_id)`` for every stream due at ``time_s``."""
        for mid, interval in self._interval_s.items():
            if mid in self._off:
                continue
            if interval is None:
                send(mid)
                continue
            due = self._due_s.get(mid, time_s)
            if time_s + 1e-9 >= due:
                send(mid)
                # keep the cadence, but never queue a burst after a pause
                self._due_s[mid] = max(due + interval, time_s + 0.5 * interval)
