"""The vehicle's thrusters: applied PWM → steady thrust through the T200 curve → first-order lag.

Steady thrust is read from the same :class:`allocator.ThrusterCurve` the allocator inverts, at
the battery's voltage of the moment (``supply_voltage_v``, set each step by the simulation from
`simulator.battery`), so the curve's asymmetry (reverse ≈ 78 % of forward) and its
zero band around neutral are simulated, not assumed away. A reversed thruster is mounted the
other way round: its curve thrust points against ``d_b``, so positive thrust along ``d_b`` comes
from a PWM below neutral and the curve's weaker reverse side (the allocator's convention,
``allocator.Thruster``). The rotor's
spin-up is a first-order lag, integrated exactly for a command held over each step::

    f[k+1] = f[k] + (f_cmd - f[k]) · (1 - exp(-dt / T))

A thrust scale per thruster (the sim file's ``plant:`` variation; 1 by default) multiplies the
curve's thrust: a plant whose thrusters push harder or softer per PWM than the curve the
allocator inverts.

The body wrench is ``tau = B f`` with the vehicle's effectiveness matrix ``Vehicle.B``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from allocator import Vehicle

__all__ = ["ThrusterBank"]

Vector = NDArray[np.float64]


class ThrusterBank:
    """All thrusters of one vehicle, with their lagged thrust (N) as state."""

    def __init__(
        self, vehicle: Vehicle, time_constant_s: float, supply_voltage_v: float | None = None,
        thrust_scale: float | Sequence[float] = 1.0,
    ) -> None:
        """``thrust_scale``: one multiplier of the curve's thrust for all, or one per thruster."""
        if not (math.isfinite(time_constant_s) and time_constant_s >= 0.0):
            raise ValueError(f"time_constant_s must be >= 0, got {time_constant_s!r}")
        scale = np.asarray(thrust_scale, dtype=np.float64)
        if scale.ndim == 0:
            scale = np.full(vehicle.n_thrusters, float(scale))
        if scale.shape != (vehicle.n_thrusters,) or not np.all(np.isfinite(scale) & (scale > 0.0)):
            raise ValueError(f"thrust_scale must be one or {vehicle.n_thrusters} finite numbers "
                             f"> 0, got {thrust_scale!r}")
        self.vehicle = vehicle
        self.time_constant_s = time_constant_s
        self.supply_voltage_v = (
            vehicle.supply_voltage_v if supply_voltage_v is None else supply_voltage_v
        )
        self.channels: tuple[int, ...] = tuple(t.channel for t in vehicle.thrusters)
        self._reversed = np.array([t.reversed for t in vehicle.thrusters], dtype=bool)
        self.thrust_scale: Vector = scale
        self._b: Vector = np.asarray(vehicle.B, dtype=np.float64)
        self._thrust_n: Vector = np.zeros(vehicle.n_thrusters, dtype=np.float64)

    @property
    def n(self) -> int:
        """Number of thrusters."""
        return len(self.channels)

    @property
    def thrust_n(self) -> Vector:
        """Current (lagged) thrust per thruster (N), a copy."""
        return self._thrust_n.copy()

    @property
    def wrench(self) -> Vector:
        """Body wrench of the current thrust, B f (N, N·m)."""
        return np.asarray(self._b @ self._thrust_n, dtype=np.float64)

    def neutral_pwm_us(self) -> Vector:
        """Neutral PWM for every thruster (µs)."""
        return np.full(self.n, float(self.vehicle.pwm_neutral_us))

    def steady_thrust_n(self, pwm_us: Vector) -> Vector:
        """Thrust each thruster settles at for a held PWM (N), along its direction d_b."""
        # Commands outside the range are refused upstream; the clip only mirrors an ESC,
        # which saturates at the ends of its calibrated range.
        pwm = np.clip(
            np.asarray(pwm_us, dtype=np.float64),
            self.vehicle.pwm_min_us,
            self.vehicle.pwm_max_us,
        )
        thrust = self._curve_thrust_n(pwm, self.supply_voltage_v) * self.thrust_scale
        return np.asarray(np.where(self._reversed, -thrust, thrust), dtype=np.float64)

    def _curve_thrust_n(self, pwm_us: Vector, voltage_v: float) -> Vector:
        """The table's thrust at any voltage inside it, blended from the two measured voltages
        around it: what `ThrusterCurve.at_voltage` interpolates (linear in voltage, then in
        PWM), without caching a curve per voltage of a falling battery."""
        table = self.vehicle.curve_table
        volts = table.voltages_v
        i = int(np.searchsorted(volts, voltage_v, side="right")) - 1
        if volts.size == 1 or voltage_v == volts[min(max(i, 0), volts.size - 1)]:
            return table.thrust_from_pwm(pwm_us, voltage_v)  # a measured voltage (cached)
        if not volts[0] <= voltage_v <= volts[-1]:
            table.at_voltage(voltage_v)  # raises AllocatorError, naming the table's range
        i = min(i, volts.size - 2)
        w = (voltage_v - volts[i]) / (volts[i + 1] - volts[i])
        lo = table.thrust_from_pwm(pwm_us, float(volts[i]))
        hi = table.thrust_from_pwm(pwm_us, float(volts[i + 1]))
        return np.asarray((1.0 - w) * lo + w * hi, dtype=np.float64)

    def step(self, pwm_us: Vector, dt_s: float) -> Vector:
        """Advance the lag by ``dt_s`` with ``pwm_us`` held; returns the new thrust (N)."""
        target = self.steady_thrust_n(pwm_us)
        tc = self.time_constant_s
        alpha = 1.0 if tc == 0.0 else 1.0 - math.exp(-dt_s / tc)
        self._thrust_n = self._thrust_n + (target - self._thrust_n) * alpha
        return self.thrust_n

    def reset(self) -> None:
        """All thrust back to zero (a stopped rotor)."""
        self._thrust_n = np.zeros(self.n, dtype=np.float64)
