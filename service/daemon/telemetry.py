"""What the daemon tells the ground station: identity heartbeat and allocation telemetry.

* HEARTBEAT at 1 Hz (MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, component 191),
  MAV_MODE_FLAG_SAFETY_ARMED set while armed.
* ACTUATOR_OUTPUT_STATUS: the thrusts in N, in thruster order (at most 10 Hz).
* NAMED_VALUE_FLOAT ``ALLOC_SCL``: the allocation's scale in [0, 1], the smallest over the
  subsystems (1 = demand accepted unscaled); ``ALLOC_SC_<x>`` per subsystem, ``<x>`` the first
  letter of its name (``ALLOC_SC_H`` horizontal, ``ALLOC_SC_V`` vertical on the BlueROV2; its
  number from 1 when two names share a letter); ``SAT_CNT``: how many thrusters sit at a thrust
  bound in the current command. NAMED_VALUE_FLOAT names hold at most 10 characters.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from allocator import Allocation, Vehicle
from mavlink_bridge import actuator_output_status, heartbeat, mavlink2, named_value_float

__all__ = [
    "NAME_SATURATION",
    "NAME_SCALE",
    "heartbeat_message",
    "subsystem_scale_names",
    "telemetry_messages",
]

NAME_SCALE = "ALLOC_SCL"
_SUBSYSTEM_SCALE_PREFIX = "ALLOC_SC_"
NAME_SATURATION = "SAT_CNT"


def heartbeat_message(*, armed: bool, failsafe: bool, custom_mode: int = 19) -> Any:
    """Our HEARTBEAT; system status CRITICAL while the pilot-input failsafe holds;
    ``custom_mode`` the assist mode (ArduSub's numbers, 19 MANUAL)."""
    status = mavlink2.MAV_STATE_CRITICAL if failsafe and armed else mavlink2.MAV_STATE_ACTIVE
    if not armed:
        status = mavlink2.MAV_STATE_STANDBY
    return heartbeat(armed=armed, system_status=status, custom_mode=custom_mode)


def subsystem_scale_names(vehicle: Vehicle) -> tuple[str, ...]:
    """NAMED_VALUE_FLOAT name of each subsystem's scale, in the vehicle's subsystem order."""
    letters = [sub.name[:1].upper() for sub in vehicle.subsystems]
    unique = all(ch.isalnum() for ch in letters) and len(set(letters)) == len(letters)
    tags = letters if unique else [str(k) for k in range(1, len(letters) + 1)]
    return tuple(_SUBSYSTEM_SCALE_PREFIX + tag for tag in tags)


def telemetry_messages(allocation: Allocation, scale_names: Sequence[str] = (), *,
                       uptime_s: float) -> list[Any]:
    """ACTUATOR_OUTPUT_STATUS and the NAMED_VALUE_FLOATs for the command now in force: the
    scale, each subsystem's scale under ``scale_names`` (:func:`subsystem_scale_names`), the
    saturation count; stamped ``uptime_s`` (s since the daemon started, on its clock)."""
    saturated = int(allocation.saturated_upper.sum() + allocation.saturated_lower.sum())
    time_boot_ms = int(uptime_s * 1000)
    per_subsystem = zip(scale_names, allocation.subsystem_scales, strict=True) \
        if scale_names else ()
    thrust_n = [float(f) for f in allocation.thrust_n]
    return [
        actuator_output_status(thrust_n, time_usec=int(uptime_s * 1e6)),
        named_value_float(NAME_SCALE, float(allocation.scale), time_boot_ms=time_boot_ms),
        *(named_value_float(name, float(value), time_boot_ms=time_boot_ms)
          for name, value in per_subsystem),
        named_value_float(NAME_SATURATION, float(saturated), time_boot_ms=time_boot_ms),
    ]
