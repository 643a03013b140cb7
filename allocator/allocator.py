"""The allocator: demanded body wrench → thrusts inside their bounds → PWM, per subsystem.

Two stages after Garus (2010): stage 1 judges and scales the demand along its own direction,
stage 2 distributes the accepted wrench over the subsystem's thrusters. Whatever the modes, the
thrusts never leave [f_min, f_max]: a stage-2 answer outside is scaled back along its direction
and flagged, never clipped per thruster (which would bend the direction of travel).

Subsystems are solved in the vehicle's order. With ``compensate_coupling`` what the earlier
subsystems' thrusters produce in a later subsystem's DOFs (on the BlueROV2, the horizontals'
roll K) is cancelled by that subsystem, so those DOFs get what was asked when the later
subsystem can produce it. How the subsystems share saturation is the ``direction_policy``
(``allocator.sequence``): each its own scale, or one scale for the whole wrench (the default:
the pilot's 6-D direction is kept).

Per call, :meth:`Allocator.allocate` runs Python generated at construction
(``allocator.fast_path``; :meth:`Allocator.fast_path_source` prints it, and a traceback through
it shows its lines). ``reference_path=True``, or the environment variable
``ROVALLOC_REFERENCE_PATH=1`` when the argument is left out, runs the reference path instead:
the plain-Python sequence (``allocator.sequence``) with every subsystem through numpy, no
generated code at all; the same results to rounding, several times slower.
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Sequence
from typing import cast

import numpy as np
import numpy.typing as npt

from allocator.allocation import Allocation, BatchAllocation, OutputPlan
from allocator.batch import allocate_rows
from allocator.codegen import source_of
from allocator.errors import AllocatorError
from allocator.fast_path import FastPathSpec, build_allocate
from allocator.geometry import DOF_NAMES, Vehicle
from allocator.modes import DirectionPolicy, Distribution, Feasibility
from allocator.pwm_table import PwmTable
from allocator.sequence import Coupling, solve_sequence, solve_sequence_priority
from allocator.subsystem import SubsystemSolver
from allocator.thruster_curve import CurveAtVoltage

__all__ = ["FLUSH_TO_ZERO", "REFERENCE_PATH_ENV", "Allocator", "effective_bounds"]

_log = logging.getLogger(__name__)
FloatArray = npt.NDArray[np.float64]
# Flags count a thruster as saturated within this fraction of its bound.
_SATURATION_RTOL = 1e-9
_LOG_INTERVAL_S = 10.0
#: Wrench components smaller in magnitude than this (N, N·m) are taken as exactly zero.
FLUSH_TO_ZERO = 1e-200
_isfinite = math.isfinite
#: Set to 1 to build every Allocator on the reference path (``reference_path`` left out).
REFERENCE_PATH_ENV = "ROVALLOC_REFERENCE_PATH"
_ENV_TRUE, _ENV_FALSE = ("1", "true", "yes", "on"), ("", "0", "false", "no", "off")


def _reference_path_from_env() -> bool:
    text = os.environ.get(REFERENCE_PATH_ENV, "")
    if text.strip().lower() in _ENV_TRUE:
        return True
    if text.strip().lower() in _ENV_FALSE:
        return False
    raise AllocatorError(f"{REFERENCE_PATH_ENV} must be 1 or 0, got {text!r}")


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
    voltage, the PWM tables, a per-mode solver per subsystem and the generated per-call function
    of ``allocator.fast_path``) is computed here, so :meth:`allocate` is a few microseconds of
    float arithmetic. ``enabled`` removes thrusters from
    the allocation (their thrust is exactly 0); ``weights`` (default all 1) weight each thruster's
    thrust in the pseudo-inverse and the minimum norm. ``compensate_coupling`` (default off)
    and ``direction_policy`` (default ``WHOLE_WRENCH``): see the module docstring and
    :meth:`allocate`. ``reference_path`` (default: ``ROVALLOC_REFERENCE_PATH``, else off): no
    generated code, see the module docstring.
    """

    def __init__(self, vehicle: Vehicle, feasibility: Feasibility = Feasibility.EXACT,
                 distribution: Distribution = Distribution.MIN_NORM,
                 enabled: Sequence[bool] | None = None,
                 supply_voltage_v: float | None = None,
                 weights: Sequence[float] | None = None,
                 compensate_coupling: bool = False,
                 direction_policy: DirectionPolicy = DirectionPolicy.WHOLE_WRENCH,
                 reference_path: bool | None = None) -> None:
        n = vehicle.n_thrusters
        self.reference_path = _reference_path_from_env() if reference_path is None \
            else bool(reference_path)
        self.vehicle = vehicle
        self.feasibility = Feasibility(feasibility)
        self.distribution = Distribution(distribution)
        self.compensate_coupling = bool(compensate_coupling)
        self.direction_policy = DirectionPolicy(direction_policy)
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
        b = vehicle.B
        solvers: list[SubsystemSolver] = []
        members_all: list[list[int]] = []
        couplings: list[Coupling | None] = []
        for sub in vehicle.subsystems:
            members = [j for j in sub.thrusters if self.enabled[j]]
            solvers.append(SubsystemSolver(b[np.ix_(list(sub.dofs), members)], lo[members],
                                           hi[members], self.feasibility, self.distribution,
                                           w[members], generated=not self.reference_path))
            couplings.append(self._coupling(b, sub.dofs, members_all)
                             if compensate_coupling else None)
            members_all.append(members)
        self._solvers = tuple(solvers)
        self._couplings = tuple(couplings)
        self._dofs = tuple(sub.dofs for sub in vehicle.subsystems)
        self._members = tuple(tuple(m) for m in members_all)
        self._pwm = PwmTable(self.curve, [t.reversed for t in vehicle.thrusters],
                             vehicle.pwm_min_us, vehicle.pwm_neutral_us, vehicle.pwm_max_us)
        neutral = vehicle.pwm_neutral_us
        # Saturation thresholds; a disabled thruster (bounds 0) or a one-sided one is never flagged
        # on the side it has no range.
        sat_hi = np.where(hi > 0.0, hi * (1.0 - _SATURATION_RTOL), np.inf)
        sat_lo = np.where(lo < 0.0, lo * (1.0 - _SATURATION_RTOL), -np.inf)
        self._out = OutputPlan(b, neutral, float(vehicle.pwm_max_us - neutral),
                               float(neutral - vehicle.pwm_min_us), sat_hi, sat_lo)
        self._neutral_result = Allocation.from_plain(
            self._out, [0.0] * n, [neutral] * n, [0.0] * 6, [0.0] * 6,
            (1.0,) * len(solvers), True, False)
        self._fast = self.allocate_reference if self.reference_path else build_allocate(
            FastPathSpec(
                solvers=self._solvers, dofs=self._dofs, members=self._members,
                couplings=self._couplings, n_thrusters=n, pwm=self._pwm, out=self._out,
                flush_to_zero=FLUSH_TO_ZERO, parse=self._parse, guarded=self._guarded,
                policy=self.direction_policy))
        self._last_log = -math.inf

    @staticmethod
    def _coupling(b: FloatArray, dofs: Sequence[int], earlier: list[list[int]]) -> Coupling | None:
        """Per DOF of a subsystem: (thruster, B entry) of every earlier subsystem's thruster that
        acts on it, in subsystem order (exact zeros left out)."""
        terms = tuple(tuple((j, float(b[i, j])) for m in earlier for j in m if b[i, j] != 0.0)
                      for i in dofs)
        return terms if any(terms) else None

    @property
    def subsystem_solvers(self) -> tuple[SubsystemSolver, ...]:
        """The per-subsystem solvers (matrices, facets), in the vehicle's subsystem order."""
        return self._solvers

    @staticmethod
    def _parse(tau_d: object) -> list[float]:
        """The full check of one wrench (the generated fast path handles the common cases)."""
        if isinstance(tau_d, str | bytes):
            raise AllocatorError("a wrench is six numbers, not a string")
        try:
            if isinstance(tau_d, list | tuple):
                values = [float(x) for x in tau_d]
            else:
                values = np.asarray(cast(npt.ArrayLike, tau_d), dtype=float).reshape(-1).tolist()
        except (TypeError, ValueError) as exc:
            raise AllocatorError(f"a wrench is six numbers: {exc}") from exc
        if len(values) != 6:
            raise AllocatorError(f"a wrench has 6 components, got {len(values)}")
        if not _isfinite(sum(values)) and not all(map(_isfinite, values)):
            raise AllocatorError("wrench holds NaN or inf")
        if min(map(abs, values)) < FLUSH_TO_ZERO:
            # Such a component is far below anything a thruster resolves, and the thrusts for it
            # would be subnormal numbers that lose the direction's precision.
            values = [0.0 if abs(x) < FLUSH_TO_ZERO else x for x in values]
        return values

    def _report_bug(self, what: str) -> None:
        now = time.monotonic()
        if now - self._last_log >= _LOG_INTERVAL_S:
            self._last_log = now
            _log.error("allocator internal check failed (%s); thrust scaled back", what)

    def allocate(self, tau_d: Sequence[float] | npt.ArrayLike) -> Allocation:
        """Allocate the demanded wrench ``tau_d`` = [X, Y, Z, K, M, N] (N, N·m).

        Each subsystem produces ``subsystem_scales[k]`` times its demand on its DOFs, along the
        demand's direction; with ``compensate_coupling`` that counts what earlier subsystems'
        thrusters produce there (``tau_achieved`` on the DOFs = scale · tau_d), and the
        cancellation is kept first: only the demand is scaled. With ``WHOLE_WRENCH`` every
        subsystem has the same scale, so ``tau_achieved`` = scale · tau_d on every controlled
        DOF, and ``tau_feasible`` = the smallest stage-1 scale · tau_d there.

        Raises :class:`AllocatorError` for NaN/inf or a wrong length (no thrust is computed).
        """
        return self._fast(tau_d)

    def allocate_reference(self, tau_d: Sequence[float] | npt.ArrayLike) -> Allocation:
        """:meth:`allocate` through the plain-Python orchestration (``allocator.sequence``)
        instead of the generated function: the same numbers. The small subsystems still run
        their generated kernels unless the allocator is on the reference path."""
        tau = self._parse(tau_d)
        ans = solve_sequence(tau, self._solvers, self._dofs, self._members, self._couplings,
                             self.vehicle.n_thrusters, self.direction_policy)
        if not _isfinite(sum(ans.thrust_n)):
            return self._guarded(tau, ans.thrust_n, ans.tau_feasible, ans.scales, ans.accepted)
        return Allocation.from_plain(self._out, ans.thrust_n, self._pwm.pwm_list(ans.thrust_n),
                                     tau, ans.tau_feasible, tuple(ans.scales), ans.accepted,
                                     ans.bounded_back)

    def allocate_priority(self, tau_pilot: Sequence[float] | npt.ArrayLike,
                          tau_priority: Sequence[float] | npt.ArrayLike) -> Allocation:
        """Allocate ``tau_priority`` first and scale only ``tau_pilot`` within what remains.

        For the pilot assists: their corrections keep their authority whatever the pilot asks
        (full forward and full yaw do not take the verticals' depth hold away), under either
        direction policy (``allocator.sequence.solve_sequence_priority``). ``tau_demanded`` is
        the sum, ``subsystem_scales`` the fraction of the pilot's part produced, and
        ``tau_achieved`` = priority + that fraction of the pilot's part on each subsystem's
        DOFs, as long as the priority itself is attainable (else as much of it as fits, along
        it, and no pilot demand). The subsystems' kernels run as in :meth:`allocate`; the
        orchestration is plain Python (both paths)."""
        pilot, prio = self._parse(tau_pilot), self._parse(tau_priority)
        ans = solve_sequence_priority(pilot, prio, self._solvers, self._dofs, self._members,
                                      self._couplings, self.vehicle.n_thrusters,
                                      self.direction_policy)
        tau = [a + b for a, b in zip(pilot, prio, strict=True)]
        if not _isfinite(sum(ans.thrust_n)):
            return self._guarded(tau, ans.thrust_n, ans.tau_feasible, ans.scales, ans.accepted)
        return Allocation.from_plain(self._out, ans.thrust_n, self._pwm.pwm_list(ans.thrust_n),
                                     tau, ans.tau_feasible, tuple(ans.scales), ans.accepted,
                                     ans.bounded_back)

    def fast_path_source(self) -> str:
        """The Python source that :meth:`allocate` runs, generated for this allocator's
        vehicle and modes. Raises :class:`AllocatorError` on the reference path (nothing is
        generated there)."""
        if self.reference_path:
            raise AllocatorError("this allocator runs the reference path: nothing is generated")
        return source_of(self._fast)

    def _guarded(self, tau: list[float], f_all: list[float], tau_f: list[float],
                 scales: list[float], accepted: bool) -> Allocation:
        # Unreachable unless there is a bug: keep the promise anyway, along the direction.
        self._report_bug("thrust outside its bounds")
        lo, hi = self.f_min_n.tolist(), self.f_max_n.tolist()
        lam = min([b / x if x > 0 else a / x for x, a, b in zip(f_all, lo, hi, strict=True)
                   if x != 0 and math.isfinite(x)] + [1.0])
        f = [x * lam if math.isfinite(x) else 0.0 for x in f_all]
        f = [min(max(x, a), b) for x, a, b in zip(f, lo, hi, strict=True)]
        return Allocation.from_plain(self._out, f, self._pwm.pwm_list(f), tau, tau_f,
                                     tuple(s * lam for s in scales), accepted, True)

    def neutral(self) -> Allocation:
        """Zero thrust on every thruster, neutral PWM (disarmed, failsafe)."""
        return self._neutral_result

    def allocate_batch(self, tau: npt.ArrayLike) -> BatchAllocation:
        """Allocate N wrenches (``tau`` of shape (N, 6), N·m and N), one row at a time.

        Row i is what :meth:`allocate` gives for ``tau[i]``: each row runs through it
        (``allocator.batch``), so the same bounds guarantee holds. Raises
        :class:`AllocatorError` for a wrong shape or any NaN/inf (naming the first bad row);
        the input is never modified.
        """
        if isinstance(tau, str | bytes):
            raise AllocatorError("wrenches are an (N, 6) array of numbers, not a string")
        try:
            t = np.array(tau, dtype=float)
        except (TypeError, ValueError) as exc:
            raise AllocatorError(f"wrenches are an (N, 6) array of numbers: {exc}") from exc
        if t.ndim != 2 or t.shape[1] != len(DOF_NAMES):
            raise AllocatorError(f"wrenches must have shape (N, 6), got {t.shape}")
        bad = ~np.isfinite(t).all(axis=1)
        if bad.any():
            raise AllocatorError(f"wrench row {int(np.argmax(bad))} holds NaN or inf")
        t[np.abs(t) < FLUSH_TO_ZERO] = 0.0
        return allocate_rows(self._fast, t, self._out.b, len(self._solvers))
