"""Pilot sticks (MAVLink MANUAL_CONTROL) → demanded body wrench tau_d = [X Y Z K M N] (N, N·m).

Sign conventions (body frame as in Fossen: x forward, y starboard, z down):

==========  ==================  ==========================================
axis        stick               wrench
==========  ==================  ==========================================
x           > 0 forward         +X (surge force forward)
y           > 0 right           +Y (sway force to starboard)
z           above neutral = up  −Z (Fossen z points down, so "up" is −Z)
r           > 0 yaw right       +N (nose to starboard)
s (ext.)    > 0 pitch up        +M (nose up)
t (ext.)    > 0 roll right      +K (starboard side down)
==========  ==================  ==========================================

Each axis is normalised to [-1, 1] (x, y, r, s, t from [-1000, 1000]; z from ArduSub's 0..1000
with 500 neutral, or the spec's -1000..1000), clamped and counted when out of range, then shaped
by a deadzone (rescaled so full stick stays 1) and an optional expo ((1−e)·v + e·v³), then scaled
by the per-DOF full-stick wrench, the live per-DOF scale and the pilot gain (one factor on
every DOF, as ArduSub's joystick gain; `service.pilot.gain`). INT16_MAX means "axis absent" (0);
s and t are read only when their bit in `enabled_extensions` is set (bit 0 = s/pitch,
bit 1 = t/roll, MAVLink MANUAL_CONTROL).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mavlink_bridge.counters import Counters
from service.config.daemon_config import PilotConfig, ZMode
from service.pilot.gain import GainLimits, PilotGain

__all__ = ["AXIS_ABSENT", "PilotCounters", "PilotMapper", "shape_axis"]

AXIS_ABSENT = 32767  # INT16_MAX: the MAVLink "axis not present" marker
_EXT_PITCH = 0x01
_EXT_ROLL = 0x02


@dataclass
class PilotCounters(Counters):
    """How often out-of-range stick values were clamped (plain int, safe to read any time)."""

    clamped: int = 0


def shape_axis(v: float, deadzone: float, expo: float) -> float:
    """Deadzone (rescaled so |v| = 1 stays 1) then expo, for a normalised stick value in [-1, 1]."""
    magnitude = abs(v)
    if magnitude <= deadzone:
        return 0.0
    magnitude = (magnitude - deadzone) / (1.0 - deadzone)
    magnitude = (1.0 - expo) * magnitude + expo * magnitude * magnitude * magnitude
    return magnitude if v > 0 else -magnitude


class PilotMapper:
    """Turns one MANUAL_CONTROL's axes into tau_d; tunable live (scales, deadzone, expo, gain).

    `wrench()` writes into one preallocated array and returns it, and the caller must copy it if
    it keeps the value past the next call; `wrench_values()` is the same as a list of floats (the
    hot path: indexing a numpy array one float at a time costs more than the arithmetic).
    """

    def __init__(self, config: PilotConfig) -> None:
        self.z_mode = config.z_mode
        self.full_stick = np.asarray(config.full_stick, dtype=float)
        self.scales = np.ones(6)
        self.deadzone = config.deadzone
        self.expo = config.expo
        self.counters = PilotCounters()
        gain = config.gain
        self.gain = PilotGain(GainLimits(gain.default, gain.min, gain.max, gain.steps))
        self.gain.listeners.append(lambda _: self._refresh())
        self._per_dof: list[float] = []  # full stick × scale × pilot gain, per DOF
        self._refresh()
        self._tau = np.zeros(6)

    def _refresh(self) -> None:
        self._per_dof = (self.full_stick * self.scales * self.gain.value).tolist()

    def set_scale(self, dof: int, scale: float) -> None:
        """Set the live scale (0..1 of full stick) of DOF index `dof` (0=X .. 5=N)."""
        self.scales[dof] = scale
        self._refresh()

    def set_gain_limits(self, limits: GainLimits) -> None:
        """The JS_GAIN_* parameters in force (`PilotGain.configure`)."""
        self.gain.configure(limits)
        self._refresh()

    def _axis(self, raw: int, low: int, high: int, neutral: int, half: float) -> float:
        if raw == AXIS_ABSENT:
            return 0.0
        if raw < low:
            raw = low
            self.counters.clamped += 1
        elif raw > high:
            raw = high
            self.counters.clamped += 1
        # shape_axis, inlined: this runs four to six times per pilot input
        v = (raw - neutral) / half
        magnitude = v if v >= 0.0 else -v
        deadzone = self.deadzone
        if magnitude <= deadzone:
            return 0.0
        magnitude = (magnitude - deadzone) / (1.0 - deadzone)
        expo = self.expo
        if expo:
            magnitude = (1.0 - expo) * magnitude + expo * magnitude * magnitude * magnitude
        return magnitude if v > 0 else -magnitude

    def wrench(
        self, x: int, y: int, z: int, r: int, s: int = 0, t: int = 0, enabled_extensions: int = 0
    ) -> np.ndarray:
        """tau_d (N, N·m) for raw MANUAL_CONTROL axes; see the module docstring for signs."""
        tau = self._tau
        tau[:] = self.wrench_values(x, y, z, r, s, t, enabled_extensions)
        return tau

    def wrench_values(
        self, x: int, y: int, z: int, r: int, s: int = 0, t: int = 0, enabled_extensions: int = 0
    ) -> list[float]:
        """`wrench()` as a new list of six floats [X, Y, Z, K, M, N] (N, N·m)."""
        gain = self._per_dof
        axis = self._axis
        if self.z_mode is ZMode.ARDUSUB:
            vz = axis(z, 0, 1000, 500, 500.0)
        else:
            vz = axis(z, -1000, 1000, 0, 1000.0)
        roll = axis(t, -1000, 1000, 0, 1000.0) if enabled_extensions & _EXT_ROLL else 0.0
        pitch = axis(s, -1000, 1000, 0, 1000.0) if enabled_extensions & _EXT_PITCH else 0.0
        return [
            gain[0] * axis(x, -1000, 1000, 0, 1000.0),
            gain[1] * axis(y, -1000, 1000, 0, 1000.0),
            -gain[2] * vz,
            gain[3] * roll,
            gain[4] * pitch,
            gain[5] * axis(r, -1000, 1000, 0, 1000.0),
        ]
