"""A dive sample as MAVLink telemetry-log records (``.tlog``, what MAVExplorer and UAV Log
Viewer open): each record is the sample's wall-clock time in microseconds since the Unix epoch
(8 bytes, big-endian) followed by one MAVLink 2 frame, as QGroundControl and MAVProxy write them.

Per sample: HEARTBEAT (the armed bit, the assist mode as custom_mode) once a second;
SERVO_OUTPUT_RAW (each thruster's PWM on its output as the vehicle file numbers them);
ACTUATOR_OUTPUT_STATUS (the thrusts, N, in thruster order); NAMED_VALUE_FLOAT ``ALLOC_SCL``
(scale), ``DEPTH`` (m), ``HEADING`` (deg), ``BATT_V`` (V, in use) and ``STICK_X/Y/Z/R``; and
the live frame itself (`service.daemon.live_view`), which carries the wrenches.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Sequence
from typing import Any

from mavlink_bridge import mavlink2

__all__ = ["TlogEncoder"]

_STAMP = struct.Struct(">Q")
_STICKS = ("STICK_X", "STICK_Y", "STICK_Z", "STICK_R")


class TlogEncoder:
    """Frames of one vehicle's dive samples, with our ids and a running sequence number."""

    def __init__(self, system_id: int, component_id: int, channels: Sequence[int]) -> None:
        self._mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._channels = tuple(channels)
        self._last_heartbeat_s = -math.inf

    def _record(self, stamp: bytes, msg: Any) -> bytes:
        frame: bytes = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256
        return stamp + frame

    def sample(self, now_s: float, *, command: Any, live: Any, mode: int, armed: bool,
               sticks: Sequence[float], depth_m: float | None, heading_rad: float | None,
               supply_v: float) -> bytes:
        """The records of one sample taken at ``now_s`` (monotonic; stamped by the wall clock)."""
        stamp = _STAMP.pack(int(time.time() * 1e6))
        usec = int(now_s * 1e6)
        ms = int(now_s * 1000) & 0xFFFFFFFF
        out = []
        if now_s - self._last_heartbeat_s >= 1.0:
            self._last_heartbeat_s = now_s
            base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
                mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
            out.append(self._record(stamp, mavlink2.MAVLink_heartbeat_message(
                mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID, base, mode,
                mavlink2.MAV_STATE_ACTIVE, 3)))
        servo = [0] * 16
        for channel, pwm in zip(self._channels, command.pwm_list(), strict=False):
            if 1 <= channel <= 16:
                servo[channel - 1] = int(pwm)
        out.append(self._record(stamp, mavlink2.MAVLink_servo_output_raw_message(
            usec & 0xFFFFFFFF, 0, *servo)))
        thrust = [float(f) for f in command.thrust_n.tolist()][:32]
        out.append(self._record(stamp, mavlink2.MAVLink_actuator_output_status_message(
            usec, len(thrust), thrust + [0.0] * (32 - len(thrust)))))
        values = {"ALLOC_SCL": float(command.scale), "BATT_V": supply_v,
                  **{name: float(v) for name, v in zip(_STICKS, sticks, strict=False)}}
        if depth_m is not None:
            values["DEPTH"] = depth_m
        if heading_rad is not None:
            values["HEADING"] = math.degrees(heading_rad) % 360.0
        for name, value in values.items():
            out.append(self._record(stamp, mavlink2.MAVLink_named_value_float_message(
                ms, name.encode(), value)))
        out.append(self._record(stamp, live))
        return b"".join(out)
