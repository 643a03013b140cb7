"""MAVLink messages the simulated autopilot publishes (pymavlink v20 common dialect objects).

- HEARTBEAT: MAV_TYPE_SUBMARINE, MAV_AUTOPILOT_ARDUPILOTMEGA or MAV_AUTOPILOT_PX4, armed flag,
  the flight mode (ArduSub's mode number; PX4: MANUAL) as custom_mode.
- ATTITUDE: roll, pitch, yaw (rad, yaw in (-pi, pi]) and body rates p, q, r (rad/s).
- LOCAL_POSITION_NED: position (m) and velocity (m/s) of CO in NED.
- SERVO_OUTPUT_RAW: port 0, servo1..16 = what each output carries (µs), 0 = no pulse.
- DEBUG_FLOAT_ARRAY "TAU_B", array_id 1: data[0:6] = applied body wrench X Y Z K M N
  (N, N·m), data[6:6+n] = thrust per thruster (N, vehicle order), the rest 0.
- TIMESYNC: the answer to a request, ``tc1`` = simulation time (ns), ``ts1`` the request's.

Timestamps are simulation time (ms or µs since the simulation started), so a lockstep run
produces identical streams.
"""

from __future__ import annotations

import enum
import math
from typing import Any

from mavlink_bridge import mavlink2
from simulator.commands import MAX_CHANNELS
from simulator.simulation import SimState, Simulation, wrap_pi

__all__ = [
    "TAU_B_ARRAY_ID",
    "TAU_B_NAME",
    "Flavour",
    "attitude",
    "autopilot_heartbeat",
    "local_position_ned",
    "servo_output_raw",
    "tau_b_array",
    "timesync_reply",
]

TAU_B_NAME = "TAU_B"
TAU_B_ARRAY_ID = 1
_DEBUG_ARRAY_LEN = 58  # DEBUG_FLOAT_ARRAY.data is float[58]

# custom_mode of a manual mode: ArduSub's MANUAL is mode number 19 (ArduSub mode enumeration);
# PX4 packs the main mode into bits 16..23 and MANUAL is main mode 1 (px4_custom_mode.h).
_ARDUSUB_MANUAL = 19
_PX4_MANUAL = 1 << 16


class Flavour(enum.Enum):
    """Which autopilot the simulator impersonates in its HEARTBEAT."""

    ARDUPILOT = "ardupilot"
    PX4 = "px4"

    @property
    def mav_autopilot(self) -> int:
        """The MAV_AUTOPILOT value of this flavour."""
        if self is Flavour.PX4:
            return int(mavlink2.MAV_AUTOPILOT_PX4)
        return int(mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA)


def autopilot_heartbeat(flavour: Flavour, armed: bool, custom_mode: int | None = None) -> Any:
    """HEARTBEAT of a submarine autopilot; ``custom_mode`` None: the flavour's manual mode."""
    base_mode = (
        mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink2.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    )
    if armed:
        base_mode |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    if custom_mode is None:
        custom_mode = _PX4_MANUAL if flavour is Flavour.PX4 else _ARDUSUB_MANUAL
    status = mavlink2.MAV_STATE_ACTIVE if armed else mavlink2.MAV_STATE_STANDBY
    return mavlink2.MAVLink_heartbeat_message(
        mavlink2.MAV_TYPE_SUBMARINE, flavour.mav_autopilot, base_mode, custom_mode, status, 3
    )


def _ms(time_s: float) -> int:
    return round(time_s * 1000.0) & 0xFFFFFFFF


def attitude(state: SimState) -> Any:
    """ATTITUDE from the Euler angles and body rates."""
    eta, nu = state.eta, state.nu
    return mavlink2.MAVLink_attitude_message(
        _ms(state.time_s), wrap_pi(float(eta[3])), wrap_pi(float(eta[4])),
        wrap_pi(float(eta[5])), float(nu[3]), float(nu[4]), float(nu[5]),
    )


def local_position_ned(sim: Simulation, state: SimState) -> Any:
    """LOCAL_POSITION_NED of CO."""
    v = sim.ned_velocity_m_s()
    eta = state.eta
    return mavlink2.MAVLink_local_position_ned_message(
        _ms(state.time_s), float(eta[0]), float(eta[1]), float(eta[2]),
        float(v[0]), float(v[1]), float(v[2]),
    )


def servo_output_raw(sim: Simulation, state: SimState) -> Any:
    """SERVO_OUTPUT_RAW with what every output carries (µs; 0 = no pulse)."""
    values = [
        min(max(sim.channel_output_us(c), 0), 0xFFFF) for c in range(1, MAX_CHANNELS + 1)
    ]
    time_usec = round(state.time_s * 1e6) & 0xFFFFFFFF  # the field is uint32
    return mavlink2.MAVLink_servo_output_raw_message(time_usec, 0, *values)


def tau_b_array(state: SimState) -> Any:
    """DEBUG_FLOAT_ARRAY "TAU_B": the applied body wrench, then thrust per thruster."""
    data = [float(x) for x in state.tau_b] + [float(f) for f in state.thrust_n]
    data = [x if math.isfinite(x) else 0.0 for x in data[:_DEBUG_ARRAY_LEN]]
    data += [0.0] * (_DEBUG_ARRAY_LEN - len(data))
    return mavlink2.MAVLink_debug_float_array_message(
        round(state.time_s * 1e6), TAU_B_NAME.encode("ascii"), TAU_B_ARRAY_ID, data
    )


def timesync_reply(request_ts1: int, time_s: float) -> Any:
    """TIMESYNC answering a request: ``tc1`` our time (ns), ``ts1`` the request's, echoed."""
    return mavlink2.MAVLink_timesync_message(round(time_s * 1e9), request_ts1)
