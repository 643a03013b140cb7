"""The simulated battery: a supply voltage that falls during a run, and how ArduSub reports it.

The thrusters produce thrust at this voltage (`simulator.thrusters.ThrusterBank`), so a daemon
that reads the T200 curve at a fixed voltage gets less thrust than it computed as the battery
drains, as on the vehicle. A schedule, not an electrochemical model: linear from ``start_v`` to
``end_v`` over ``drain_s`` of simulation time, then held (a BlueROV2's 4S battery runs from about
16.8 V down to 13 V in a dive)::

    battery:              # optional; absent: a constant supply at thrusters.supply_voltage_v
      start_v: 16.8       # V at t = 0; null: thrusters.supply_voltage_v (or the vehicle file's)
      end_v: 13.0         # V from drain_s on; null: start_v (a constant supply)
      drain_s: 600        # simulation seconds from start_v to end_v

Both voltages must be inside the vehicle's thrust table. Reported as ArduPilot does with an analog
battery monitor and no cell monitoring (``libraries/GCS_MAVLink/GCS_Common.cpp``,
``send_sys_status`` and ``send_battery_status``): SYS_STATUS ``voltage_battery`` (mV; current and
remaining unknown, −1) in the EXTENDED_STATUS stream group, and BATTERY_STATUS id 0 with the total
in ``voltages[0]`` and UINT16_MAX in the other cells (the MAVLink spec's rule for a battery
without cell voltages) in EXTRA3; their default rates are ArduSub's (`simulator.streams`).
"""

from __future__ import annotations

from dataclasses import dataclass

from pydantic import TypeAdapter, ValidationError

from allocator.declare import config_problem
from mavlink_bridge import mavlink2
from simulator.base.errors import SimConfigError
from simulator.sim_file import BatterySection

__all__ = ["BATTERY_STATUS_ID", "SYS_STATUS_ID", "BatterySchedule", "battery_schedule",
           "battery_status", "parse_battery", "sys_status"]

SYS_STATUS_ID = 1
BATTERY_STATUS_ID = 147
_UNKNOWN_MV = 0xFFFF
_SENSOR_BATTERY = int(mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY)
_SECTION = TypeAdapter(BatterySection)


@dataclass(frozen=True)
class BatterySchedule:
    """Supply voltage against simulation time: linear from start to end, then held."""

    start_v: float
    end_v: float
    drain_s: float = 600.0

    @classmethod
    def constant(cls, voltage_v: float) -> BatterySchedule:
        """A supply that never drains."""
        return cls(voltage_v, voltage_v)

    def voltage_v(self, time_s: float) -> float:
        """The supply voltage at ``time_s`` (simulation s)."""
        if time_s >= self.drain_s or self.start_v == self.end_v:
            return self.end_v
        return self.start_v + (self.end_v - self.start_v) * max(0.0, time_s) / self.drain_s


def battery_schedule(section: BatterySection | None, path: str, default_v: float,
                     range_v: tuple[float, float]) -> BatterySchedule:
    """The schedule of a validated ``battery:`` section (None: absent, a constant supply at
    ``default_v``); both voltages must lie in ``range_v`` (the thrust table).

    Raises:
        SimConfigError: a voltage outside ``range_v``.
    """
    if section is None:
        return BatterySchedule.constant(default_v)
    start_v = default_v if section.start_v is None else section.start_v
    end_v = start_v if section.end_v is None else section.end_v
    lo, hi = range_v
    for key, value in (("start_v", start_v), ("end_v", end_v)):
        if not lo <= value <= hi:
            raise SimConfigError(path, f"battery.{key}",
                                 value, f"must be within the thrust table's {lo:g}-{hi:g} V")
    return BatterySchedule(start_v, end_v, section.drain_s)


def parse_battery(raw: object, path: str, default_v: float,
                  range_v: tuple[float, float]) -> BatterySchedule:
    """The ``battery:`` section (None: absent) of the sim config at ``path``, as read from the
    file (declared in `simulator.sim_file.BatterySection`).

    Raises:
        SimConfigError: an unknown key, a value that is not a number, a voltage outside
            ``range_v`` (the thrust table) or a drain time that is not > 0.
    """
    if raw is None:
        return BatterySchedule.constant(default_v)
    try:
        section = _SECTION.validate_python(raw)
    except ValidationError as exc:
        problem = config_problem(exc, BatterySection, indexed=True, prefix="battery")
        raise SimConfigError(path, problem.key, problem.value, problem.reason) from exc
    return battery_schedule(section, path, default_v, range_v)


def _mv(voltage_v: float) -> int:
    return min(max(round(voltage_v * 1000.0), 0), _UNKNOWN_MV - 1)


def sys_status(voltage_v: float) -> mavlink2.MAVLink_sys_status_message:
    """SYS_STATUS with the battery voltage (a healthy battery monitor, nothing else reported)."""
    return mavlink2.MAVLink_sys_status_message(
        _SENSOR_BATTERY, _SENSOR_BATTERY, _SENSOR_BATTERY, 0, _mv(voltage_v), -1, -1,
        0, 0, 0, 0, 0, 0)


def battery_status(voltage_v: float) -> mavlink2.MAVLink_battery_status_message:
    """BATTERY_STATUS id 0: the total in cell 0, no cell voltages, the rest unknown."""
    cells = [_mv(voltage_v)] + [_UNKNOWN_MV] * 9
    return mavlink2.MAVLink_battery_status_message(
        0, int(mavlink2.MAV_BATTERY_FUNCTION_UNKNOWN), int(mavlink2.MAV_BATTERY_TYPE_UNKNOWN),
        0x7FFF, cells, -1, -1, -1, -1, 0, int(mavlink2.MAV_BATTERY_CHARGE_STATE_OK))
