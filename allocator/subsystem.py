"""One subsystem's allocation: stage 1, stage 2 and the bounds guard, precomputed at construction.

For small subsystems (d <= 3 DOFs, full rank, a null space of dimension <= 1) the per-call path
is unrolled plain-Python float arithmetic: at this size numpy's per-call overhead (about 1 µs per
operation) costs far more than the arithmetic itself (measured in bench/allocator.py). Larger
subsystems use the same algorithm through numpy.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from allocator.distribution import BoundedMinNorm, weighted_pinv
from allocator.feasibility import ZonotopeFacets, garus_tau_max, symmetric_limits
from allocator.modes import Distribution, Feasibility

__all__ = ["BOUNDED_BACK_RTOL", "SubsystemAnswer", "SubsystemSolver"]

#: A guard scale-back smaller than this (relative) is rounding at a vertex, not a real overshoot.
BOUNDED_BACK_RTOL = 1e-9
# A facet only limits a ray moving towards it; below this c·u (|u| <= 1) the ray runs along it
# and rounding noise would otherwise divide h by ~0.
_TOWARDS = 1e-14
_FAST_MAX_DOFS = 3
_FAST_MAX_FACETS = 24


class SubsystemAnswer(NamedTuple):
    """Thrusts and bookkeeping of one subsystem for one demand."""

    thrust_n: list[float]
    tau_feasible: list[float]
    stage1_scale: float
    accepted: bool
    scale: float  # final: T f = scale · tau_demanded on the subsystem's DOFs
    bounded_back: bool


def _box_limit(f: list[float], lb: list[float], ub: list[float]) -> float:
    """Largest lam (inf if f = 0) with lam·f inside [lb, ub]; lb <= 0 <= ub."""
    lam = math.inf
    for x, lo, hi in zip(f, lb, ub, strict=True):
        if x > 0.0:
            r = hi / x
        elif x < 0.0:
            r = lo / x
        else:
            continue
        if r < lam:
            lam = r
    return lam


def _pad3(rows: npt.NDArray[np.float64]) -> list[tuple[float, float, float]]:
    out = np.zeros((rows.shape[0], 3))
    out[:, : rows.shape[1]] = rows
    return [(a, b, c) for a, b, c in out.tolist()]


class SubsystemSolver:
    """Everything one subsystem needs per call, built once from T (d × n) and the bounds."""

    def __init__(self, t_mat: npt.ArrayLike, f_min_n: npt.ArrayLike, f_max_n: npt.ArrayLike,
                 feasibility: Feasibility, distribution: Distribution,
                 weights: npt.ArrayLike | None = None) -> None:
        t = np.asarray(t_mat, dtype=float)
        self.t_mat = t
        self.d, self.n = t.shape
        self.feasibility = feasibility
        self.distribution = distribution
        self.lb: list[float] = np.asarray(f_min_n, dtype=float).tolist()
        self.ub: list[float] = np.asarray(f_max_n, dtype=float).tolist()
        self.tau_max: list[float] = garus_tau_max(t, symmetric_limits(self.lb, self.ub)).tolist()
        self.facets = ZonotopeFacets.build(t, self.lb, self.ub)
        self.pinv = weighted_pinv(t, weights) if self.n else np.zeros((0, self.d))
        self.min_norm = BoundedMinNorm.build(t, self.lb, self.ub, weights)
        k = self.min_norm.null.shape[1]
        self.fast = (self.n > 0 and self.d <= _FAST_MAX_DOFS and self.facets.basis is None
                     and k <= 1 and self.facets.normals.shape[0] <= _FAST_MAX_FACETS)
        if self.fast:
            self._facets3 = [(*c, h) for c, h in zip(_pad3(self.facets.normals),
                                                      self.facets.offsets.tolist(), strict=True)]
            self._pinv3 = _pad3(self.pinv)
            self._g3 = _pad3(self.min_norm.pinv)
            self._null: list[float] | None = self.min_norm.null[:, 0].tolist() if k == 1 else None
            self._root_w: list[float] = self.min_norm.root_w.tolist()
            self._lb_g: list[float] = self.min_norm.lb.tolist()
            self._ub_g: list[float] = self.min_norm.ub.tolist()
            self._empty_gap = 1e-9 * self.min_norm.box_scale

    # -- stage 1 ---------------------------------------------------------------------------
    def _exact_limit(self, u: list[float]) -> float:
        """Largest c (inf if unbounded) with c·u attainable."""
        if not self.fast:
            return float(self.facets.limit_batch(np.array(u)[None, :])[0])
        u0, u1, u2 = [*u, 0.0, 0.0][:3]
        limit = math.inf
        for c0, c1, c2, h in self._facets3:
            ct = c0 * u0 + c1 * u1 + c2 * u2
            if ct > _TOWARDS:
                r = h / ct
                if r < limit:
                    limit = r
        return max(limit, 0.0)

    def _stage1(self, u: list[float], m: float) -> tuple[float, bool]:
        """Magnitude c with tau_f = c·u, and whether the demand was accepted unscaled."""
        if self.feasibility is Feasibility.NONE:
            return m, True
        if self.feasibility is Feasibility.GARUS:
            sigma_u = 0.0
            for ui, tm in zip(u, self.tau_max, strict=True):
                if ui != 0.0:
                    sigma_u += abs(ui) / tm if tm > 0.0 else math.inf
            if sigma_u * m <= 1.0:  # eq. (6)
                return m, True
            return 1.0 / sigma_u, False  # eq. (8) without its division by tau_d1
        limit = self._exact_limit(u)
        return (m, True) if limit >= m else (limit, False)

    # -- stage 2 ---------------------------------------------------------------------------
    def _pinv(self, u: list[float]) -> list[float]:
        if not self.fast:
            return (self.pinv @ np.array(u)).tolist()  # type: ignore[no-any-return]
        u0, u1, u2 = [*u, 0.0, 0.0][:3]
        return [p0 * u0 + p1 * u1 + p2 * u2 for p0, p1, p2 in self._pinv3]

    def _min_norm(self, tau: list[float]) -> list[float] | None:
        if not self.fast:
            f = self.min_norm.solve(np.array(tau))
            return None if f is None else f.tolist()
        t0, t1, t2 = [*tau, 0.0, 0.0][:3]
        g0 = [p0 * t0 + p1 * t1 + p2 * t2 for p0, p1, p2 in self._g3]
        nv = self._null
        if nv is None:
            for g, low, up in zip(g0, self._lb_g, self._ub_g, strict=True):
                if not low <= g <= up:
                    return None
        else:
            # f = g0 + alpha·n; each bound gives an interval for alpha, and since g0 ⟂ n the
            # minimum norm is alpha = 0 clipped into their intersection.
            lo, hi = -math.inf, math.inf
            for g, v, low, up in zip(g0, nv, self._lb_g, self._ub_g, strict=True):
                if -1e-15 <= v <= 1e-15:
                    if not low <= g <= up:
                        return None
                    continue
                a, b = (low - g) / v, (up - g) / v
                if a > b:
                    a, b = b, a
                if a > lo:
                    lo = a
                if b < hi:
                    hi = b
            if lo > hi:
                if lo - hi > self._empty_gap:
                    return None
                alpha = 0.5 * (lo + hi)
            else:
                alpha = 0.0 if lo <= 0.0 <= hi else (lo if lo > 0.0 else hi)
            g0 = [g + alpha * v for g, v in zip(g0, nv, strict=True)]
        return [g / r for g, r in zip(g0, self._root_w, strict=True)]

    def _solve_fast(self, tau: list[float], m: float) -> SubsystemAnswer:
        """solve() for small subsystems: the same steps, unrolled on plain floats."""
        u0, u1, u2 = ([x / m for x in tau] + [0.0, 0.0])[:3]
        feas = self.feasibility
        accepted = True
        c = m
        if feas is Feasibility.EXACT:
            limit = math.inf
            for a0, a1, a2, h in self._facets3:
                ct = a0 * u0 + a1 * u1 + a2 * u2
                if ct > _TOWARDS:
                    r = h / ct
                    if r < limit:
                        limit = r
            if limit < m:
                c, accepted = max(limit, 0.0), False
        elif feas is Feasibility.GARUS:
            c, accepted = self._stage1([u0, u1, u2][: self.d], m)
        t0, t1, t2 = u0 * c, u1 * c, u2 * c
        tau_f = [t0, t1, t2][: self.d]
        s1 = c / m
        lb, ub = self.lb, self.ub
        f = self._min_norm(tau_f) if self.distribution is Distribution.MIN_NORM else None
        if f is not None:
            lam = 1.0
            for x, lo, hi in zip(f, lb, ub, strict=True):
                if x > hi:
                    lam = min(lam, hi / x)
                elif x < lo:
                    lam = min(lam, lo / x)
            scale = s1 * lam
            back = lam < 1.0 - BOUNDED_BACK_RTOL
        else:
            f = [p0 * u0 + p1 * u1 + p2 * u2 for p0, p1, p2 in self._pinv3]
            limit = _box_limit(f, lb, ub)
            lam = c if c < limit else limit
            scale = lam / m
            back = limit < c * (1.0 - BOUNDED_BACK_RTOL)
        f = [min(max(x * lam, lo), hi) for x, lo, hi in zip(f, lb, ub, strict=True)]
        return SubsystemAnswer(f, tau_f, s1, accepted, scale, back)

    # -- the whole subsystem ---------------------------------------------------------------
    def solve(self, tau: list[float]) -> SubsystemAnswer:
        """Allocate one demand (finite floats, length d) to this subsystem's thrusters."""
        m = max(map(abs, tau), default=0.0)
        if m == 0.0 or self.n == 0:
            ok = m == 0.0
            scale = 1.0 if ok else 0.0
            return SubsystemAnswer([0.0] * self.n, [0.0] * self.d, scale, ok, scale, False)
        if self.fast:
            return self._solve_fast(tau, m)
        # Work on the unit-max direction so that 1e300-sized demands neither overflow nor lose
        # their direction; every stage is homogeneous in the demand's magnitude.
        u = [x / m for x in tau]
        c, accepted = self._stage1(u, m)
        s1 = c / m
        tau_f = [x * c for x in u]
        f = self._min_norm(tau_f) if self.distribution is Distribution.MIN_NORM else None
        if f is not None:
            lam = min(1.0, _box_limit(f, self.lb, self.ub))
            scale = s1 * lam
            back = lam < 1.0 - BOUNDED_BACK_RTOL
        else:
            # Pseudo-inverse (chosen, or the fallback for an unattainable pass-through demand):
            # along the direction, then scaled back inside the box. Never clipped per thruster.
            f = self._pinv(u)
            limit = _box_limit(f, self.lb, self.ub)
            lam = min(c, limit)
            scale = lam / m
            back = limit < c * (1.0 - BOUNDED_BACK_RTOL)
        # After the scaling only rounding is left to remove (an ulp or so past a bound).
        f = [min(max(x * lam, lo), hi) for x, lo, hi in zip(f, self.lb, self.ub, strict=True)]
        return SubsystemAnswer(f, tau_f, s1, accepted, scale, back)
