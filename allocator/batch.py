"""The batch path: many wrenches at once, vectorised with numpy over the rows.

Each step is the per-call path's (``allocator.kernels``, ``SubsystemSolver._solve_general``)
written on columns: stage 1 (exact facets, Garus, none), the pseudo-inverse with its guard, and
the bounded minimum norm on full-rank subsystems with a null space of dimension <= 1 (the
interval on the null-space coefficient). Other minimum-norm subsystems (least-distance
programming) loop over their rows with the per-call solver. Where the per-call path works on
plain floats the columns repeat its order of operations, so most results agree to the last bit.
Rows are processed in chunks to bound memory (N × facets arrays).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from allocator.allocation import BatchAllocation
from allocator.kernels import BOUNDED_BACK_RTOL, TOWARDS
from allocator.modes import Distribution, Feasibility
from allocator.pwm_table import PwmTable
from allocator.subsystem import SubsystemSolver

__all__ = ["CHUNK_ROWS", "BatchResult", "Coupling", "allocate_rows", "solve_subsystem_rows"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
#: Per DOF of a later subsystem: (earlier thruster, its B entry on that DOF) terms, in order.
Coupling = tuple[tuple[tuple[int, float], ...], ...]
#: Rows per chunk: keeps the (rows × facets) temporaries to a few MB.
CHUNK_ROWS = 4096

_KEEP = 1.0 - BOUNDED_BACK_RTOL


class BatchResult(NamedTuple):
    """The batch's answer and how many rows the final bounds check had to scale back."""

    allocation: BatchAllocation
    guard_rows: int


class _Rows(NamedTuple):
    thrust: FloatArray  # (N, n)
    tau_f: FloatArray  # (N, d)
    accepted: BoolArray
    scale: FloatArray
    back: BoolArray


def _dot3(rows: Sequence[Sequence[float]], u: FloatArray) -> FloatArray:
    """Column j = rows[j] · u per row, summed in the kernels' order (N × len(rows))."""
    out = np.empty((u.shape[0], len(rows)))
    d = u.shape[1]
    for j, row in enumerate(rows):
        acc = row[0] * u[:, 0]
        for i in range(1, d):
            acc = acc + row[i] * u[:, i]
        out[:, j] = acc
    return out


def _stage1(solver: SubsystemSolver, u: FloatArray, m: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Magnitude c per row (tau_f = c·u) and whether the row was accepted unscaled."""
    feas = solver.feasibility
    if feas is Feasibility.NONE:
        return m.copy(), np.ones(m.shape, dtype=bool)
    if feas is Feasibility.GARUS:
        sigma = np.zeros(m.shape)
        with np.errstate(divide="ignore"):
            for i, tm in enumerate(solver.tau_max):
                term = np.abs(u[:, i]) / tm if tm > 0.0 else np.where(u[:, i] != 0.0, np.inf, 0.0)
                sigma = sigma + term
            accepted = sigma * m <= 1.0
            return np.where(accepted, m, 1.0 / sigma), accepted
    if solver.plan is not None:
        pairs = solver.plan.facet_pairs
        ct = _dot3([p[:3] for p in pairs], np.pad(u, ((0, 0), (0, 3 - u.shape[1]))))
        h_plus = np.array([p[3] for p in pairs])
        h_minus = np.array([p[4] for p in pairs])
        with np.errstate(divide="ignore", invalid="ignore"):
            r_plus = np.where(ct > TOWARDS, h_plus / ct, np.inf)
            r_minus = np.where(ct < -TOWARDS, h_minus / -ct, np.inf)
        limit = np.minimum(r_plus.min(axis=1, initial=np.inf), r_minus.min(axis=1, initial=np.inf))
        limit = np.maximum(limit, 0.0)
    else:
        limit = np.maximum(solver.facets.limit_batch(u), 0.0)
    accepted = ~(limit < m)
    return np.where(accepted, m, limit), accepted


def _min_norm_rows(solver: SubsystemSolver, tau_f: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Bounded minimum-norm thrusts per row, and which rows had an answer."""
    rows = tau_f.shape[0]
    plan = solver.plan
    if plan is None:
        f = np.zeros((rows, solver.n))
        ok = np.zeros(rows, dtype=bool)
        for r in range(rows):
            sol = solver.min_norm.solve(tau_f[r])
            if sol is not None:
                f[r], ok[r] = sol, True
        return f, ok
    g = _dot3([row[: solver.d] for row in plan.g_rows], tau_f)
    lb_g, ub_g = np.array(plan.lb_g), np.array(plan.ub_g)
    ok = np.ones(rows, dtype=bool)
    if plan.null is None:
        ok &= np.all((g >= lb_g) & (g <= ub_g), axis=1)
        f = g
    else:
        lo = np.full(rows, -np.inf)
        hi = np.full(rows, np.inf)
        for j, v in enumerate(plan.null):
            x = g[:, j]
            if -1e-15 <= v <= 1e-15:
                ok &= (lb_g[j] <= x) & (x <= ub_g[j])
                continue
            first, second = (ub_g[j], lb_g[j]) if v < 0.0 else (lb_g[j], ub_g[j])
            lo = np.maximum(lo, (first - x) / v)
            hi = np.minimum(hi, (second - x) / v)
        empty = lo > hi
        ok &= ~empty | (lo - hi <= plan.empty_gap)
        with np.errstate(invalid="ignore"):
            alpha = np.where(empty, 0.5 * (lo + hi),
                             np.where((lo <= 0.0) & (hi >= 0.0), 0.0, np.where(lo > 0.0, lo, hi)))
        alpha = np.where(ok, alpha, 0.0)
        f = g + alpha[:, None] * np.array(plan.null)[None, :]
    if plan.root_w is not None:
        f = f / np.array(plan.root_w)
    return f, ok


def solve_subsystem_rows(solver: SubsystemSolver, tau: FloatArray) -> _Rows:
    """One subsystem for N finite demands (N × d): what ``solver.kernel`` gives row by row."""
    rows, d, n = tau.shape[0], solver.d, solver.n
    m = np.abs(tau).max(axis=1, initial=0.0)
    nonzero = m != 0.0
    thrust = np.zeros((rows, n))
    tau_f = np.zeros((rows, d))
    if n == 0 or not nonzero.any():
        scale = np.where(nonzero, 0.0, 1.0)
        return _Rows(thrust, tau_f, ~nonzero, scale, np.zeros(rows, dtype=bool))
    accepted = np.ones(rows, dtype=bool)
    scale = np.ones(rows)
    back = np.zeros(rows, dtype=bool)
    idx = np.flatnonzero(nonzero)
    mm = m[idx]
    # The unit-max direction, as in the per-call path (no overflow for 1e300 demands).
    u = tau[idx] / mm[:, None]
    c, acc = _stage1(solver, u, mm)
    s1 = c / mm
    tf = u * c[:, None]
    lb, ub = np.array(solver.lb), np.array(solver.ub)
    f = np.zeros((idx.size, n))
    lam = np.ones(idx.size)
    sc = np.ones(idx.size)
    bb = np.zeros(idx.size, dtype=bool)
    ok = np.zeros(idx.size, dtype=bool)
    if solver.distribution is Distribution.MIN_NORM:
        f_mn, ok = _min_norm_rows(solver, tf)
        f[ok] = f_mn[ok]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(f > ub, ub / f, np.where(f < lb, lb / f, 1.0))
        lam_mn = np.minimum(1.0, ratio.min(axis=1))
        lam = np.where(ok, lam_mn, lam)
        sc = np.where(ok, s1 * lam_mn, sc)
        bb = np.where(ok, lam_mn < _KEEP, bb)
    todo = ~ok
    if todo.any():
        # Pseudo-inverse (chosen, or the fallback for an unattainable pass-through demand).
        u_p, c_p, m_p = u[todo], c[todo], mm[todo]
        if solver.plan is not None:
            f_p = _dot3([row[:d] for row in solver.plan.pinv_rows], u_p)
        else:
            f_p = u_p @ solver.pinv.T
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(f_p > 0.0, ub / f_p, np.where(f_p < 0.0, lb / f_p, np.inf))
        limit = ratio.min(axis=1)
        lam_p = np.where(c_p < limit, c_p, limit)
        f[todo], lam[todo] = f_p, lam_p
        sc[todo] = lam_p / m_p
        bb[todo] = limit < c_p * _KEEP
    # After the scaling only rounding is left to remove (an ulp or so past a bound).
    thrust[idx] = np.minimum(np.maximum(f * lam[:, None], lb), ub)
    tau_f[idx] = tf
    accepted[idx], scale[idx], back[idx] = acc, sc, bb
    return _Rows(thrust, tau_f, accepted, scale, back)


def _chunk(tau: FloatArray, solvers: Sequence[SubsystemSolver], dofs: Sequence[Sequence[int]],
           members: Sequence[Sequence[int]], couplings: Sequence[Coupling | None],
           n: int) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray, BoolArray]:
    rows = tau.shape[0]
    thrust = np.zeros((rows, n))
    tau_f = np.zeros((rows, tau.shape[1]))
    scales = np.ones((rows, len(solvers)))
    accepted = np.ones(rows, dtype=bool)
    back = np.zeros(rows, dtype=bool)
    for k, (solver, sub_dofs, sub_members, coupling) in enumerate(
            zip(solvers, dofs, members, couplings, strict=True)):
        demand = tau[:, list(sub_dofs)]
        offsets: FloatArray | None = None
        if coupling is not None:
            offsets = np.zeros(demand.shape)
            for i, terms in enumerate(coupling):
                acc = np.zeros(rows)
                for j, coef in terms:
                    acc = acc + coef * thrust[:, j]
                offsets[:, i] = acc
            demand = demand - offsets
        ans = solve_subsystem_rows(solver, demand)
        thrust[:, list(sub_members)] = ans.thrust
        tau_f[:, list(sub_dofs)] = ans.tau_f if offsets is None else ans.tau_f + offsets
        scales[:, k] = ans.scale
        accepted &= ans.accepted
        back |= ans.back
    return thrust, tau_f, scales, accepted, back


def allocate_rows(tau: FloatArray, solvers: Sequence[SubsystemSolver],
                  dofs: Sequence[Sequence[int]], members: Sequence[Sequence[int]],
                  couplings: Sequence[Coupling | None], f_min_n: FloatArray, f_max_n: FloatArray,
                  b: FloatArray, pwm: PwmTable) -> BatchResult:
    """The allocator's batch: finite, flushed demands (N × 6) → :class:`BatchResult`."""
    rows, n = tau.shape[0], b.shape[1]
    parts = [_chunk(tau[s:s + CHUNK_ROWS], solvers, dofs, members, couplings, n)
             for s in range(0, rows, CHUNK_ROWS)]
    if parts:
        thrust, tau_f, scales, accepted, back = (np.concatenate(p)
                                                 for p in zip(*parts, strict=True))
    else:
        thrust, tau_f = np.zeros((0, n)), np.zeros((0, tau.shape[1]))
        scales, accepted, back = np.zeros((0, len(solvers))), np.zeros(0, bool), np.zeros(0, bool)
    # The per-call path's final check, on every row: unreachable unless there is a bug.
    outside = ~np.all((thrust >= f_min_n) & (thrust <= f_max_n), axis=1)
    guard_rows = int(outside.sum())
    if guard_rows:
        f = thrust[outside]
        fin = np.isfinite(f)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(fin & (f > 0), f_max_n / f, np.where(fin & (f < 0), f_min_n / f, 1.0))
        lam = np.minimum(ratio.min(axis=1), 1.0)
        thrust[outside] = np.clip(np.where(fin, f * lam[:, None], 0.0), f_min_n, f_max_n)
        scales[outside] *= lam[:, None]
        back |= outside
    achieved = thrust @ b.T
    for arr in (thrust, tau_f, scales, accepted, back, achieved):
        arr.setflags(write=False)
    pwm_us = pwm.pwm_batch(thrust)
    pwm_us.setflags(write=False)
    scale = scales.min(axis=1, initial=1.0)
    scale.setflags(write=False)
    demanded = tau.copy()
    demanded.setflags(write=False)
    return BatchResult(BatchAllocation(thrust, pwm_us, demanded, tau_f, achieved, scale, scales,
                                       accepted, back), guard_rows)
