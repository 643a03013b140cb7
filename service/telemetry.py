"""What the daemon tells the ground station: identity heartbeat and allocation telemetry.

* HEARTBEAT at 1 Hz (MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, component 191),
  MAV_MODE_FLAG_SAFETY_ARMED set while armed.
* ACTUATOR_OUTPUT_STATUS: the thrusts in N, in thruster order (at most 10 Hz).
* NAMED_VALUE_FLOAT ``ALLOC_SCL``: the stage-1 scale in [0, 1] (1 = demand accepted unscaled);
  ``SAT_CNT``: how many thrusters sit at a thrust bound in the current command.
"""

from __future__ import annotations

import time
from typing import Any

from allocator import Allocation
from mavlink_bridge import actuator_output_status, heartbeat, mavlink2, named_value_float

__all__ = ["NAME_SATURATION", "NAME_SCALE", "heartbeat_message", "telemetry_messages"]

NAME_SCALE = "ALLOC_SCL"
NAME_SATURATION = "SAT_CNT"
_BOOT_S = time.monotonic()


def heartbeat_message(*, armed: bool, failsafe: bool) -> Any:
    """Our HEARTBEAT; system status CRITICAL while the pilot-input failsafe holds."""
    status = mavlink2.MAV_STATE_CRITICAL if failsafe and armed else mavlink2.MAV_STATE_ACTIVE
    if not armed:
        status = mavlink2.MAV_STATE_STANDBY
    return heartbeat(armed=armed, system_status=status)


def telemetry_messages(allocation: Allocation) -> list[Any]:
    """ACTUATOR_OUTPUT_STATUS and the two NAMED_VALUE_FLOATs for the command now in force."""
    now = time.monotonic() - _BOOT_S
    saturated = int(allocation.saturated_upper.sum() + allocation.saturated_lower.sum())
    time_boot_ms = int(now * 1000)
    return [
        actuator_output_status([float(f) for f in allocation.thrust_n], time_usec=int(now * 1e6)),
        named_value_float(NAME_SCALE, float(allocation.scale), time_boot_ms=time_boot_ms),
        named_value_float(NAME_SATURATION, float(saturated), time_boot_ms=time_boot_ms),
    ]
