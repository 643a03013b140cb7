"""One subsystem's allocation: stage 1, stage 2 and the bounds guard, precomputed at construction.

Small subsystems (d <= 3 DOFs, full rank, a null space of dimension <= 1) run a plain-float
kernel specialised to the modes (``allocator.kernels``); larger ones run the same algorithm
through numpy (:meth:`SubsystemSolver._solve_general`), and so does every subsystem of a solver
built with ``generated=False`` (the reference path).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from allocator.distribution import BoundedMinNorm, weighted_pinv
from allocator.feasibility import (
    ZonotopeFacets,
    garus_ray,
    garus_sigma,
    garus_tau_max,
    symmetric_limits,
)
from allocator.kernels import BOUNDED_BACK_RTOL, Kernel, KernelAnswer, SmallPlan, make_small_kernel
from allocator.modes import Distribution, Feasibility

__all__ = ["BOUNDED_BACK_RTOL", "SubsystemAnswer", "SubsystemSolver"]

_FAST_MAX_DOFS = 3
_FAST_MAX_FACETS = 24


class SubsystemAnswer(NamedTuple):
    """Thrusts and bookkeeping of one subsystem for one demand."""

    thrust_n: list[float]
    tau_feasible: list[float]  # what stage 1 asks of the thrusters (the fixed part included)
    stage1_scale: float
    accepted: bool
    scale: float  # final: T f = fixed + scale · tau_demanded on the subsystem's DOFs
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


def _ray_limit(a: list[float], v: list[float], lb: list[float], ub: list[float]) -> float:
    """Largest lam (inf if v = 0) with a + lam·v inside [lb, ub], for a inside."""
    lam = math.inf
    for x, y, lo, hi in zip(a, v, lb, ub, strict=True):
        if y > 0.0:
            r = (hi - x) / y
        elif y < 0.0:
            r = (lo - x) / y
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
                 weights: npt.ArrayLike | None = None, *, generated: bool = True) -> None:
        t = np.asarray(t_mat, dtype=float)
        self.generated = bool(generated)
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
        self._variants: dict[tuple[bool, bool], Kernel] = {}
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
        if self.n == 0:
            self.kernel = self._solve_empty
        elif self.plan is not None and self.generated:
            self.kernel = self._variants[False, False] = make_small_kernel(self.plan)
        else:
            # the reference path: the same algorithm through numpy, no generated code
            self.kernel = self._solve_general

    def kernel_for(self, *, fixed: bool, cap: bool) -> Kernel:
        """The per-call solver variant: with a fixed part, with a cap on the scale, or plain
        (the small kernels are generated per variant, on first use)."""
        if self.plan is None or not self.generated:
            return self.kernel
        key = (fixed, cap)
        kernel = self._variants.get(key)
        if kernel is None:
            kernel = self._variants[key] = make_small_kernel(self.plan, fixed=fixed, cap=cap)
        return kernel

    def solve(self, tau: Sequence[float], fixed: Sequence[float] | None = None,
              cap: float | None = None) -> SubsystemAnswer:
        """Allocate one demand (finite floats, length d) to this subsystem's thrusters.

        ``fixed``: produced first, whatever the demand; the demand is scaled on top of it
        (T f = fixed + scale·tau). ``cap``: the scale may not exceed it. Not both at once.
        """
        kernel = self.kernel_for(fixed=fixed is not None, cap=cap is not None)
        return SubsystemAnswer(*kernel(list(tau), fixed, cap))

    def _solve_empty(self, tau: Sequence[float], fixed: Sequence[float] | None = None,
                     cap: float | None = None) -> KernelAnswer:
        # As the kernels: nothing asked is all given (scale 1), a cap notwithstanding.
        ok = max(map(abs, tau), default=0.0) == 0.0
        ok = ok and (fixed is None or max(map(abs, fixed), default=0.0) == 0.0)
        scale = 1.0 if ok else 0.0
        return [], [0.0] * self.d, scale, ok, scale, False

    # -- the general (numpy) path ------------------------------------------------------------
    def _stage1(self, u: list[float], c_max: float,
                fixed: list[float] | None) -> tuple[float, bool]:
        """Magnitude c <= c_max with tau_f = fixed + c·u, and whether the fixed part is out."""
        if self.feasibility is Feasibility.NONE:
            return c_max, False
        if fixed is not None:
            if self.feasibility is Feasibility.GARUS:
                return garus_ray(fixed, u, self.tau_max, c_max)
            limit, out = self.facets.limit_from(fixed, u)
            return (0.0, True) if out else (min(limit, c_max), False)
        if self.feasibility is Feasibility.GARUS:
            sigma_u = garus_sigma(u, self.tau_max)
            if sigma_u * c_max <= 1.0:  # eq. (6)
                return c_max, False
            return 1.0 / sigma_u, False  # eq. (8) without its division by tau_d1
        limit = max(float(self.facets.limit_batch(np.array(u)[None, :])[0]), 0.0)
        return min(limit, c_max), False

    def _solve_general(self, tau: Sequence[float], fixed: Sequence[float] | None = None,
                       cap: float | None = None) -> KernelAnswer:
        m = max(map(abs, tau), default=0.0)
        e = None if fixed is None else [float(x) for x in fixed]
        if m == 0.0 and (e is None or not any(e)):
            return [0.0] * self.n, [0.0] * self.d, 1.0, True, 1.0, False
        # Work on the unit-max direction so that 1e300-sized demands neither overflow nor lose
        # their direction; every stage is homogeneous in the demand's magnitude.
        u = [x / m for x in tau] if m > 0.0 else [0.0] * self.d
        c_max = m if cap is None else m * cap
        c, out = self._stage1(u, c_max, e)
        accepted = not out and c == m
        s1 = c / m if m > 0.0 else (0.0 if out else 1.0)
        base = [0.0] * self.d if e is None else e
        tau_f = [b + x * c for b, x in zip(base, u, strict=True)]
        f: list[float] | None = None
        if self.distribution is Distribution.MIN_NORM:
            sol = self.min_norm.solve(np.array(tau_f))
            f = None if sol is None else sol.tolist()
        if f is not None:
            lam = min(1.0, _box_limit(f, self.lb, self.ub))
            scale = s1 * lam
            back = lam < 1.0 - BOUNDED_BACK_RTOL
            f = [x * lam for x in f]
        else:
            # Pseudo-inverse (chosen, or the fallback for an unattainable pass-through demand):
            # from the fixed part along the direction, inside the box. Never clipped per thruster.
            a = (self.pinv @ np.array(base)).tolist()
            v = (self.pinv @ np.array(u)).tolist()
            if all(lo <= x <= hi for x, lo, hi in zip(a, self.lb, self.ub, strict=True)):
                limit = max(_ray_limit(a, v, self.lb, self.ub), 0.0)
                lam = min(c, limit)
                scale = lam / m if m > 0.0 else 1.0
                back = limit < c * (1.0 - BOUNDED_BACK_RTOL)
                f = [x + y * lam for x, y in zip(a, v, strict=True)]
            else:  # the fixed part alone leaves the box: as much of it as fits, no demand
                lam = min(1.0, _box_limit(a, self.lb, self.ub))
                scale, back, accepted = 0.0, True, False
                f = [x * lam for x in a]
        # After the scaling only rounding is left to remove (an ulp or so past a bound).
        f = [min(max(x, lo), hi) for x, lo, hi in zip(f, self.lb, self.ub, strict=True)]
        if cap is not None:  # (m · cap) / m can come back an ulp above the cap
            s1, scale = min(s1, cap), min(scale, cap)
        return f, tau_f, s1, accepted, scale, back
