"""Stage 1, feasibility: how much of a demanded wrench a subsystem can produce.

Two methods, both scaling the demand along its own direction:

* Garus (2010), "An algorithm of determination of feasible forces and moments for multipropeller
  underwater robot", eqs. (2), (6), (8): the octahedron with vertices tau_i^max on each axis.
* The exact attainable set, the zonotope {T f : f_min <= f <= f_max} (direct allocation, Durham
  1993): every facet of a zonotope in R^d is parallel to d - 1 generators, so its supporting
  half-spaces c·x <= h(c) are precomputed once and one call is a matrix-vector product and a min.

Both also answer the question with a fixed part: the largest c with p + c·u inside the set, for a
fixed p (e.g. a cross-coupling compensation that must be produced whatever the demand) and a
direction u (:func:`garus_ray`, :meth:`ZonotopeFacets.limit_from`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = [
    "ZonotopeFacets",
    "garus_eq8",
    "garus_feasible",
    "garus_ray",
    "garus_sigma",
    "garus_sum",
    "garus_tau_max",
    "octahedron_volume",
    "symmetric_limits",
    "zonotope_volume",
]

FloatArray = npt.NDArray[np.float64]

# Rank decisions on unit-scaled matrices; far above rounding, far below any real geometry.
_RANK_RTOL = 1e-9
#: A fixed part this far (relative) past the set's boundary is still taken as on it (rounding).
INSIDE_RTOL = 1e-9


def symmetric_limits(f_min_n: npt.ArrayLike, f_max_n: npt.ArrayLike) -> FloatArray:
    """Per thruster f_sym = min(f_max, |f_min|): the paper assumes |f| <= f_max (eq. 3).

    With asymmetric bounds, using f_max would let the octahedron demand more reverse thrust than
    exists; the smaller magnitude keeps the paper's promise (never demand the impossible) at the
    cost of some conservatism.
    """
    return np.asarray(np.minimum(np.asarray(f_max_n, dtype=float),
                                 -np.asarray(f_min_n, dtype=float)))


def garus_tau_max(t_mat: npt.ArrayLike, f_sym_n: npt.ArrayLike) -> FloatArray:
    """Garus' tau_i^max = sum_j |T_ij| f_j^max (the maxima listed before eq. 6)."""
    return np.asarray(np.abs(np.asarray(t_mat, dtype=float)) @ np.asarray(f_sym_n, dtype=float))


def garus_sum(tau: npt.ArrayLike, tau_max: npt.ArrayLike) -> float:
    """Left side of eq. (6), sum_i |tau_i| / tau_i^max; inf when a demanded axis has tau_max 0."""
    total = 0.0
    for t, m in zip(np.asarray(tau, dtype=float).tolist(),
                    np.asarray(tau_max, dtype=float).tolist(), strict=True):
        if t != 0.0:
            total += abs(t) / m if m > 0.0 else math.inf
    return total


def garus_feasible(tau: npt.ArrayLike, tau_max: npt.ArrayLike) -> tuple[FloatArray, float, bool]:
    """(tau', scale, accepted): eq. (6) test, then eq. (8) in its non-singular form.

    Eq. (8) gives the point where the ray through tau meets the octahedron's face; it divides by
    tau_d1, but the same point is tau / sum_i |tau_i| / tau_i^max, which is defined for X = 0 too.
    """
    t = np.asarray(tau, dtype=float)
    total = garus_sum(t, tau_max)
    if total <= 1.0:
        return t.copy(), 1.0, True
    scale = 1.0 / total  # 0.0 when total is inf
    return t * scale, scale, False


def garus_sigma(x: Sequence[float], tau_max: Sequence[float]) -> float:
    """Eq. (6)'s sum, sum_i |x_i| / tau_i^max; inf when a demanded axis has tau_max 0."""
    total = 0.0
    for xi, m in zip(x, tau_max, strict=True):
        if xi != 0.0:
            total += abs(xi) / m if m > 0.0 else math.inf
    return total


def garus_ray(fixed: Sequence[float], u: Sequence[float], tau_max: Sequence[float],
              c_max: float) -> tuple[float, bool]:
    """(c, outside): the largest c in [0, c_max] with ``fixed + c·u`` inside the octahedron of
    eq. (6), and whether ``fixed`` itself is outside it (then c is 0).

    Eq. (6)'s sum along the ray, g(c) = sum_i |p_i + c u_i| / tau_i^max, is convex and linear
    between the points where a component changes sign, so the crossing g(c) = 1 is found on
    the first piece that ends above 1. With ``fixed`` = 0 this is eq. (8)'s point.
    """
    p, v, m = list(fixed), list(u), list(tau_max)
    g0 = garus_sigma(p, m)
    if g0 > 1.0 + INSIDE_RTOL:
        return 0.0, True
    if c_max <= 0.0:
        return 0.0, False
    ends = sorted({-pi / vi for pi, vi in zip(p, v, strict=True)
                   if vi != 0.0 and 0.0 < -pi / vi < c_max})
    c0 = 0.0
    for end in [*ends, c_max]:
        mid = 0.5 * (c0 + end)
        # slope of g on (c0, end): the signs of the components are constant there
        slope = 0.0
        for pi, vi, mi in zip(p, v, m, strict=True):
            if vi != 0.0:
                x = pi + mid * vi
                sign = 1.0 if x > 0.0 else -1.0 if x < 0.0 else math.copysign(1.0, vi)
                slope += sign * vi / mi if mi > 0.0 else math.inf
        if slope > 0.0:
            reach = c0 + max(1.0 - g0, 0.0) / slope  # where g reaches 1 on this piece
            if reach < end:
                return reach, False
        g0 = garus_sigma([pi + end * vi for pi, vi in zip(p, v, strict=True)], m)
        c0 = end
    return c_max, False


def garus_eq8(tau: npt.ArrayLike, tau_max: npt.ArrayLike) -> FloatArray:
    """Eq. (8) exactly as printed (3 DOFs, tau_d1 != 0); kept as the reference for tests."""
    t1, t2, t3 = (float(x) for x in np.asarray(tau, dtype=float))
    m1, m2, m3 = (float(x) for x in np.asarray(tau_max, dtype=float))
    p1 = math.copysign(1.0, t1) / (1.0 / m1 + abs(t2 / t1) / m2 + abs(t3 / t1) / m3)
    p2 = math.copysign(1.0, t2) * abs(t2 / t1 * p1)
    p3 = math.copysign(1.0, t3) * abs(t3 / t1 * p1)
    return np.array([p1, p2, p3])


def _normals(t_r: FloatArray) -> FloatArray:
    """Unit normals (both signs) of every candidate facet of the zonotope of t_r's columns."""
    r, n = t_r.shape
    if r == 1:
        return np.array([[1.0], [-1.0]])
    found: dict[tuple[float, ...], FloatArray] = {}
    for subset in itertools.combinations(range(n), r - 1):
        m = t_r[:, list(subset)]
        _, s, vt = np.linalg.svd(m.T)
        if s.size < r - 1 or s[-1] <= _RANK_RTOL * max(float(s[0]), 1e-300):
            continue  # the subset does not span a (d-1)-plane: no facet parallel to it
        c = vt[-1]
        c = c / np.linalg.norm(c)
        c = c if c[np.argmax(np.abs(c) > 1e-12)] > 0 else -c
        found.setdefault(tuple(np.round(c, 12).tolist()), c)
    if not found:
        return np.zeros((0, r))
    cs = np.array(list(found.values()))
    return np.vstack([cs, -cs])


@dataclass(frozen=True, eq=False)
class ZonotopeFacets:
    """Supporting half-spaces c·x <= h of the attainable set of one subsystem.

    When the subsystem's columns do not span all its DOFs (e.g. a thruster disabled), the set is
    flat: ``basis`` (d × r) spans it and a demand with a component outside it gets scale 0.
    """

    dim: int
    basis: FloatArray | None
    normals: FloatArray
    offsets: FloatArray

    @classmethod
    def build(cls, t_mat: npt.ArrayLike, f_min_n: npt.ArrayLike,
              f_max_n: npt.ArrayLike) -> ZonotopeFacets:
        """Precompute normals and offsets h(c) = sum_j max(c·t_j f_max_j, c·t_j f_min_j)."""
        t = np.asarray(t_mat, dtype=float)
        lb, ub = np.asarray(f_min_n, dtype=float), np.asarray(f_max_n, dtype=float)
        d = t.shape[0]
        basis: FloatArray | None = None
        t_r = t
        if t.shape[1] == 0 or not np.any(t):
            return cls(d, np.zeros((d, 0)), np.zeros((0, 0)), np.zeros(0))
        u, s, _ = np.linalg.svd(t)
        rank = int(np.sum(s > _RANK_RTOL * float(s[0])))
        if rank < d:
            basis = u[:, :rank]
            t_r = basis.T @ t
        normals = _normals(t_r)
        ct = normals @ t_r
        offsets = np.maximum(ct * ub, ct * lb).sum(axis=1)
        for arr in (normals, offsets):
            arr.setflags(write=False)
        return cls(d, basis, normals, offsets)

    def _reduce(self, tau: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Coordinates in the attainable set's span, and a mask of rows that leave the span."""
        if self.basis is None:
            return tau, np.zeros(tau.shape[0], dtype=bool)
        coords = tau @ self.basis
        residual = tau - coords @ self.basis.T
        size = np.abs(tau).max(axis=1)
        outside = np.abs(residual).max(axis=1) > 1e-9 * size
        return coords, outside

    def limit_batch(self, tau: npt.ArrayLike) -> FloatArray:
        """Largest s >= 0 (inf if unbounded) with s·tau attainable, per row of ``tau`` (N × d)."""
        t = np.atleast_2d(np.asarray(tau, dtype=float))
        coords, outside = self._reduce(t)
        if self.normals.shape[0] == 0:
            return np.where(np.any(t != 0.0, axis=1), 0.0, np.inf)
        ct = coords @ self.normals.T
        # A facet only limits the ray when the ray moves towards it; the small threshold keeps
        # rounding noise (c·tau ~ 1e-17 for a ray along the facet) from dividing h by ~0.
        tiny = 1e-14 * np.abs(coords).max(axis=1, keepdims=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(ct > tiny, self.offsets / np.where(ct > tiny, ct, 1.0), np.inf)
        limit = np.maximum(ratio.min(axis=1), 0.0)
        return np.where(outside, 0.0, limit)

    def limit_from(self, fixed: npt.ArrayLike, u: npt.ArrayLike) -> tuple[float, bool]:
        """(c, outside): the largest c >= 0 (inf if unbounded) with ``fixed + c·u`` attainable,
        and whether ``fixed`` itself is not attainable (then c is 0)."""
        p = np.asarray(fixed, dtype=float)[None, :]
        v = np.asarray(u, dtype=float)[None, :]
        p_c, p_out = self._reduce(p)
        v_c, v_out = self._reduce(v) if np.any(v) else (np.zeros_like(p_c), np.zeros(1, bool))
        if self.normals.shape[0] == 0:
            return (0.0, True) if np.any(p) else (0.0 if np.any(v) else math.inf, False)
        cp = (p_c @ self.normals.T)[0]
        slack = self.offsets - cp
        tol = INSIDE_RTOL * max(float(np.abs(self.offsets).max(initial=0.0)), 1e-300)
        if bool(p_out[0]) or np.any(slack < -tol):
            return 0.0, True
        if bool(v_out[0]):
            return 0.0, False
        ct = (v_c @ self.normals.T)[0]
        tiny = 1e-14 * float(np.abs(v_c).max(initial=0.0))
        towards = ct > tiny
        if not np.any(towards):
            return math.inf, False
        return max(float((np.maximum(slack[towards], 0.0) / ct[towards]).min()), 0.0), False

    def scale_batch(self, tau: npt.ArrayLike) -> FloatArray:
        """Largest s in [0, 1] with s·tau attainable, per row of ``tau`` (N × d)."""
        return np.minimum(1.0, self.limit_batch(tau))

    def scale(self, tau: npt.ArrayLike) -> float:
        """Largest s in [0, 1] with s·tau attainable (one wrench of length d)."""
        return float(self.scale_batch(np.asarray(tau, dtype=float)[None, :])[0])


def zonotope_volume(t_mat: npt.ArrayLike, f_min_n: npt.ArrayLike,
                    f_max_n: npt.ArrayLike) -> float:
    """Volume of {T f : f_min <= f <= f_max}: sum over d-subsets of |det T_S| prod (ub - lb)_S."""
    t = np.asarray(t_mat, dtype=float)
    width = np.asarray(f_max_n, dtype=float) - np.asarray(f_min_n, dtype=float)
    d, n = t.shape
    return float(sum(abs(np.linalg.det(t[:, list(s)])) * np.prod(width[list(s)])
                     for s in itertools.combinations(range(n), d)))


def octahedron_volume(tau_max: npt.ArrayLike) -> float:
    """Volume of Garus' cross-polytope with half-axes tau_max: 2^d / d! prod tau_max."""
    m = np.asarray(tau_max, dtype=float)
    return float(2.0 ** m.size / math.factorial(m.size) * np.prod(m))
