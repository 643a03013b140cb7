"""One subsystem's allocation: stage 1, stage 2 and the bounds guard, precomputed at construction.

Small subsystems (d <= 3 DOFs, full rank, a null space of dimension <= 1) run a plain-float
kernel specialised to the modes (``allocator.kernels``); larger ones run the same algorithm
through numpy (:meth:`SubsystemSolver._solve_general`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from allocator.distribution import BoundedMinNorm, weighted_pinv
from allocator.feasibility import ZonotopeFacets, garus_tau_max, symmetric_limits
from allocator.kernels import (
    BOUNDED_BACK_RTOL,
    Kernel,
    KernelAnswer,
    SmallPlan,
    garus_sigma,
    make_small_kernel,
)
from allocator.modes import Distribution, Feasibility

__all__ = ["BOUNDED_BACK_RTOL", "SubsystemAnswer", "SubsystemSolver"]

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


def _pad3(rows: npt.NDArray[np.float64]) -> tuple[tuple[float, float, float], ...]:
    out = np.zeros((rows.shape[0], 3))
    out[:, : rows.shape[1]] = rows
    return tuple((a, b, c) for a, b, c in out.tolist())


def _facet_pairs(facets: ZonotopeFacets) -> tuple[tuple[float, float, float, float, float], ...]:
    """(c, h(c), h(-c)) per normal c; ZonotopeFacets lists each normal and then its opposite."""
    normals, offsets = facets.normals, facets.offsets
    half = normals.shape[0] // 2
    if normals.shape[0] % 2 == 0 and np.array_equal(normals[half:], -normals[:half]):
        return tuple((*c, h, g) for c, h, g in zip(_pad3(normals[:half]), offsets[:half].tolist(),
                                                    offsets[half:].tolist(), strict=True))
    # No opposite: that side never limits (h = inf).
    return tuple((*c, h, math.inf) for c, h in zip(_pad3(normals), offsets.tolist(), strict=True))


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
        self.plan: SmallPlan | None = None
        self.kernel: Kernel
        if self.fast:
            mn = self.min_norm
            root_w = mn.root_w.tolist()
            tm = [*self.tau_max, 1.0, 1.0]  # padded axes have no demand, any tau_max > 0 will do
            self.plan = SmallPlan(
                d=self.d, n=self.n, feasibility=feasibility, distribution=distribution,
                facet_pairs=_facet_pairs(self.facets),
                tau_max=(tm[0], tm[1], tm[2]),
                pinv_rows=_pad3(self.pinv), g_rows=_pad3(mn.pinv),
                null=tuple(mn.null[:, 0].tolist()) if k == 1 else None,
                root_w=None if all(r == 1.0 for r in root_w) else tuple(root_w),
                lb_g=tuple(mn.lb.tolist()), ub_g=tuple(mn.ub.tolist()),
                empty_gap=1e-9 * mn.box_scale, lb=tuple(self.lb), ub=tuple(self.ub))
            self.kernel = make_small_kernel(self.plan)
        elif self.n == 0:
            self.kernel = self._solve_empty
        else:
            self.kernel = self._solve_general

    def solve(self, tau: list[float]) -> SubsystemAnswer:
        """Allocate one demand (finite floats, length d) to this subsystem's thrusters."""
        return SubsystemAnswer(*self.kernel(tau))

    def _solve_empty(self, tau: Sequence[float]) -> KernelAnswer:
        ok = max(map(abs, tau), default=0.0) == 0.0
        scale = 1.0 if ok else 0.0
        return [], [0.0] * self.d, scale, ok, scale, False

    # -- the general (numpy) path ------------------------------------------------------------
    def _stage1(self, u: list[float], m: float) -> tuple[float, bool]:
        """Magnitude c with tau_f = c·u, and whether the demand was accepted unscaled."""
        if self.feasibility is Feasibility.NONE:
            return m, True
        if self.feasibility is Feasibility.GARUS:
            sigma_u = garus_sigma(u, self.tau_max)
            if sigma_u * m <= 1.0:  # eq. (6)
                return m, True
            return 1.0 / sigma_u, False  # eq. (8) without its division by tau_d1
        limit = max(float(self.facets.limit_batch(np.array(u)[None, :])[0]), 0.0)
        return (m, True) if limit >= m else (limit, False)

    def _solve_general(self, tau: Sequence[float]) -> KernelAnswer:
        m = max(map(abs, tau), default=0.0)
        if m == 0.0:
            return [0.0] * self.n, [0.0] * self.d, 1.0, True, 1.0, False
        # Work on the unit-max direction so that 1e300-sized demands neither overflow nor lose
        # their direction; every stage is homogeneous in the demand's magnitude.
        u = [x / m for x in tau]
        c, accepted = self._stage1(u, m)
        s1 = c / m
        tau_f = [x * c for x in u]
        f: list[float] | None = None
        if self.distribution is Distribution.MIN_NORM:
            sol = self.min_norm.solve(np.array(tau_f))
            f = None if sol is None else sol.tolist()
        if f is not None:
            lam = min(1.0, _box_limit(f, self.lb, self.ub))
            scale = s1 * lam
            back = lam < 1.0 - BOUNDED_BACK_RTOL
        else:
            # Pseudo-inverse (chosen, or the fallback for an unattainable pass-through demand):
            # along the direction, then scaled back inside the box. Never clipped per thruster.
            f = (self.pinv @ np.array(u)).tolist()
            limit = _box_limit(f, self.lb, self.ub)
            lam = min(c, limit)
            scale = lam / m
            back = limit < c * (1.0 - BOUNDED_BACK_RTOL)
        # After the scaling only rounding is left to remove (an ulp or so past a bound).
        f = [min(max(x * lam, lo), hi) for x, lo, hi in zip(f, self.lb, self.ub, strict=True)]
        return f, tau_f, s1, accepted, scale, back
