"""The allocator: demanded body wrench → thrusts inside their bounds → PWM, per subsystem.

Two stages after Garus (2010): stage 1 judges and scales the demand along its own direction,
stage 2 distributes the accepted wrench over the subsystem's thrusters. Whatever the modes, the
thrusts never leave [f_min, f_max]: a stage-2 answer outside is scaled back along its direction
and flagged, never clipped per thruster (which would bend the direction of travel).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from allocator.allocation import Allocation
from allocator.errors import AllocatorError
from allocator.geometry import DOF_NAMES, Vehicle
from allocator.modes import Distribution, Feasibility
from allocator.subsystem import SubsystemSolver
from allocator.thruster_curve import ZERO_THRUST_N, CurveAtVoltage

__all__ = ["FLUSH_TO_ZERO", "Allocator", "effective_bounds"]

_log = logging.getLogger(__name__)
FloatArray = npt.NDArray[np.float64]
# Flags count a thruster as saturated within this fraction of its bound.
_SATURATION_RTOL = 1e-9
_LOG_INTERVAL_S = 10.0
#: Wrench components smaller in magnitude than this (N, N·m) are taken as exactly zero.
FLUSH_TO_ZERO = 1e-200


def effective_bounds(vehicle: Vehicle, voltage_v: float) -> tuple[FloatArray, FloatArray]:
    """Per-thruster (f_min, f_max) in N: the configured limits, narrowed to what the thrust
    curve can give at ``voltage_v`` inside the vehicle's PWM range (a reversed thruster pushes
    along d_b with the curve's reverse side)."""
    curve = vehicle.curve_table.at_voltage(voltage_v)
    t_lo, t_hi = curve.thrust_range_in_pwm_n(vehicle.pwm_min_us, vehicle.pwm_max_us)
    lo, hi = [], []
    for t in vehicle.thrusters:
        c_lo, c_hi = (-t_hi, -t_lo) if t.reversed else (t_lo, t_hi)
        lo.append(max(t.f_min_n, c_lo))
        hi.append(min(t.f_max_n, c_hi))
    return np.array(lo), np.array(hi)


class Allocator:
    """Allocates demanded wrenches for one vehicle with fixed modes (build a new one to change).

    Everything expensive (facet normals, pseudo-inverses, null spaces, the curve at the supply
    voltage) is computed here, so :meth:`allocate` is a few microseconds of float arithmetic.
    ``enabled`` removes thrusters from the allocation (their thrust is exactly 0); ``weights``
    (default all 1) weight each thruster's thrust in the pseudo-inverse and the minimum norm.
    """

    def __init__(self, vehicle: Vehicle, feasibility: Feasibility = Feasibility.EXACT,
                 distribution: Distribution = Distribution.MIN_NORM,
                 enabled: Sequence[bool] | None = None,
                 supply_voltage_v: float | None = None,
                 weights: Sequence[float] | None = None) -> None:
        n = vehicle.n_thrusters
        self.vehicle = vehicle
        self.feasibility = Feasibility(feasibility)
        self.distribution = Distribution(distribution)
        self.enabled: tuple[bool, ...] = tuple(True for _ in range(n)) if enabled is None \
            else tuple(bool(e) for e in enabled)
        if len(self.enabled) != n:
            raise AllocatorError(f"enabled has {len(self.enabled)} entries for {n} thrusters")
        w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
        if w.shape != (n,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise AllocatorError("weights must be n finite positive numbers")
        self.supply_voltage_v = float(vehicle.supply_voltage_v if supply_voltage_v is None
                                      else supply_voltage_v)
        self.curve: CurveAtVoltage = vehicle.curve_table.at_voltage(self.supply_voltage_v)
        lo, hi = effective_bounds(vehicle, self.supply_voltage_v)
        mask = np.array(self.enabled)
        lo, hi = np.where(mask, lo, 0.0), np.where(mask, hi, 0.0)
        for arr in (lo, hi):
            arr.setflags(write=False)
        self.f_min_n: FloatArray = lo
        self.f_max_n: FloatArray = hi
        self._lo: list[float] = lo.tolist()
        self._hi: list[float] = hi.tolist()
        self._b = vehicle.B
        self._subsystems: list[tuple[list[int], list[int], SubsystemSolver]] = []
        for sub in vehicle.subsystems:
            members = [j for j in sub.thrusters if self.enabled[j]]
            t_mat = vehicle.B[np.ix_(list(sub.dofs), members)]
            solver = SubsystemSolver(t_mat, lo[members], hi[members], self.feasibility,
                                     self.distribution, w[members])
            self._subsystems.append((list(sub.dofs), members, solver))
        self._reversed = [t.reversed for t in vehicle.thrusters]
        self._pwm_lo, self._pwm_hi = float(vehicle.pwm_min_us), float(vehicle.pwm_max_us)
        self._neutral = vehicle.pwm_neutral_us
        self._last_log = -math.inf
        # Saturation thresholds; a disabled thruster (bounds 0) or a one-sided one is never flagged
        # on the side it has no range.
        self._sat_hi = np.where(hi > 0.0, hi * (1.0 - _SATURATION_RTOL), np.inf)
        self._sat_lo = np.where(lo < 0.0, lo * (1.0 - _SATURATION_RTOL), -np.inf)

    @property
    def subsystem_solvers(self) -> tuple[SubsystemSolver, ...]:
        """The per-subsystem solvers (matrices, facets), in the vehicle's subsystem order."""
        return tuple(s for _, _, s in self._subsystems)

    @staticmethod
    def _parse(tau_d: Sequence[float] | npt.ArrayLike) -> list[float]:
        if isinstance(tau_d, str | bytes):
            raise AllocatorError("a wrench is six numbers, not a string")
        try:
            if isinstance(tau_d, list | tuple):
                values = [float(x) for x in tau_d]
            else:
                values = np.asarray(tau_d, dtype=float).reshape(-1).tolist()
        except (TypeError, ValueError) as exc:
            raise AllocatorError(f"a wrench is six numbers: {exc}") from exc
        if len(values) != len(DOF_NAMES):
            raise AllocatorError(f"a wrench has 6 components, got {len(values)}")
        if not math.isfinite(sum(values)) and not all(map(math.isfinite, values)):
            raise AllocatorError("wrench holds NaN or inf")
        if min(map(abs, values)) < FLUSH_TO_ZERO:
            # Such a component is far below anything a thruster resolves, and the thrusts for it
            # would be subnormal numbers that lose the direction's precision.
            values = [0.0 if abs(x) < FLUSH_TO_ZERO else x for x in values]
        return values

    def _pwm(self, j: int, f: float) -> int:
        if abs(f) <= ZERO_THRUST_N:
            return self._neutral
        p = self.curve.pwm_from_thrust_scalar(-f if self._reversed[j] else f)
        return round(min(max(p, self._pwm_lo), self._pwm_hi))

    def _report_bug(self, what: str) -> None:
        now = time.monotonic()
        if now - self._last_log >= _LOG_INTERVAL_S:
            self._last_log = now
            _log.error("allocator internal check failed (%s); thrust scaled back", what)

    def allocate(self, tau_d: Sequence[float] | npt.ArrayLike) -> Allocation:
        """Allocate the demanded wrench ``tau_d`` = [X, Y, Z, K, M, N] (N, N·m).

        Raises :class:`AllocatorError` for NaN/inf or a wrong length (no thrust is computed).
        """
        tau = self._parse(tau_d)
        n = len(self._lo)
        f_all = [0.0] * n
        tau_f = [0.0] * 6
        scales: list[float] = []
        accepted = True
        back = False
        for dofs, members, solver in self._subsystems:
            ans = solver.solve([tau[i] for i in dofs])
            for j, x in zip(members, ans.thrust_n, strict=True):
                f_all[j] = x
            for i, x in zip(dofs, ans.tau_feasible, strict=True):
                tau_f[i] = x
            scales.append(ans.scale)
            accepted = accepted and ans.accepted
            back = back or ans.bounded_back
        lo, hi = self._lo, self._hi
        if not all(a <= x <= b for x, a, b in zip(f_all, lo, hi, strict=True)):
            # Unreachable unless there is a bug: keep the promise anyway, along the direction.
            self._report_bug("thrust outside its bounds")
            lam = min([b / x if x > 0 else a / x for x, a, b in zip(f_all, lo, hi, strict=True)
                       if x != 0 and math.isfinite(x)] + [1.0])
            f_all = [x * lam if math.isfinite(x) else 0.0 for x in f_all]
            f_all = [min(max(x, a), b) for x, a, b in zip(f_all, lo, hi, strict=True)]
            scales = [s * lam for s in scales]
            back = True
        return self._result(tau, tau_f, f_all, scales, accepted, back)

    def _result(self, tau: list[float], tau_f: list[float], f_all: list[float],
                scales: list[float], accepted: bool, back: bool) -> Allocation:
        neutral = self._neutral
        pwm_list = [self._pwm(j, x) if x != 0.0 else neutral for j, x in enumerate(f_all)]
        up_span, down_span = self._pwm_hi - neutral, neutral - self._pwm_lo
        norm = [(p - neutral) / (up_span if p >= neutral else down_span) for p in pwm_list]
        thrust = np.array(f_all)
        achieved = self._b @ thrust
        demanded = np.array(tau)
        return Allocation(
            thrust_n=thrust,
            pwm_us=np.array(pwm_list, dtype=np.int64),
            command_norm=np.array(norm),
            tau_demanded=demanded,
            tau_feasible=np.array(tau_f),
            tau_achieved=achieved,
            tau_unallocated=demanded - achieved,
            scale=min(scales, default=1.0),
            subsystem_scales=tuple(scales),
            feasible=accepted,
            saturated_upper=thrust >= self._sat_hi,
            saturated_lower=thrust <= self._sat_lo,
            bounded_back=back,
        )

    def neutral(self) -> Allocation:
        """Zero thrust on every thruster, neutral PWM (disarmed, failsafe)."""
        zeros6 = [0.0] * 6
        return self._result(zeros6, zeros6, [0.0] * len(self._lo),
                            [1.0] * len(self._subsystems), True, False)
