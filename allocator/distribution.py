"""Stage 2, distribution: thrusts f with T f = tau for a wrench stage 1 accepted.

* Weighted pseudo-inverse (Fossen 2011, ch. 11.2.2): f = W^-1 T^T (T W^-1 T^T)^-1 tau, the
  unconstrained minimiser of f^T W f. It ignores the bounds; the allocator guards the answer.
* Bounded minimum norm: the minimiser of f^T W f with T f = tau and f_min <= f <= f_max.
  Written as f = f0 + N z (f0 the pseudo-inverse answer, N an orthonormal null-space basis, both
  in W-scaled coordinates) it is the point nearest the origin of a polytope in z: a closed-form
  interval when the null space is one-dimensional (4 thrusters, 3 DOFs), least-distance
  programming otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from allocator.least_distance import least_distance

__all__ = ["BoundedMinNorm", "weighted_pinv"]

FloatArray = npt.NDArray[np.float64]

_RANK_RTOL = 1e-9
# The box is widened by this fraction of its largest bound before solving: at a vertex of the
# attainable set the feasible thrusts shrink to a point that rounding can make look empty. The
# allocator's final guard brings any such overshoot (~1e-12 relative) back inside.
BOX_RELAX = 1e-11


def weighted_pinv(t_mat: npt.ArrayLike, weights: npt.ArrayLike | None = None) -> FloatArray:
    """W-weighted right pseudo-inverse (n × d) of T; rank-deficient T handled through the SVD."""
    t = np.asarray(t_mat, dtype=float)
    w = np.ones(t.shape[1]) if weights is None else np.asarray(weights, dtype=float)
    root = 1.0 / np.sqrt(w)
    return np.asarray(root[:, None] * np.linalg.pinv(t * root[None, :], rcond=_RANK_RTOL))


@dataclass(frozen=True, eq=False)
class BoundedMinNorm:
    """Precomputed pieces of the bounded minimum-(weighted-)norm problem of one subsystem."""

    t_mat: FloatArray
    pinv: FloatArray  # n × d, W-scaled coordinates
    null: FloatArray  # n × k orthonormal, W-scaled coordinates
    root_w: FloatArray  # W^(1/2) per thruster
    lb: FloatArray  # bounds in W-scaled coordinates, already widened by BOX_RELAX
    ub: FloatArray
    box_scale: float

    @classmethod
    def build(cls, t_mat: npt.ArrayLike, f_min_n: npt.ArrayLike, f_max_n: npt.ArrayLike,
              weights: npt.ArrayLike | None = None) -> BoundedMinNorm:
        """Factor T once (SVD) for all later solves."""
        t = np.asarray(t_mat, dtype=float)
        n = t.shape[1]
        w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
        root_w = np.sqrt(w)
        t_g = t / root_w[None, :]
        if n and np.any(t_g):
            _, s, vt = np.linalg.svd(t_g)
            rank = int(np.sum(s > _RANK_RTOL * float(s[0])))
        else:
            vt, rank = np.eye(n), 0
        lb = np.asarray(f_min_n, dtype=float) * root_w
        ub = np.asarray(f_max_n, dtype=float) * root_w
        box_scale = max(float(np.abs(np.concatenate([lb, ub, [1.0]])).max()), 1e-300)
        relax = BOX_RELAX * box_scale
        return cls(t, np.linalg.pinv(t_g, rcond=_RANK_RTOL), vt[rank:].T.copy(), root_w,
                   lb - relax, ub + relax, box_scale)

    def solve(self, tau: npt.ArrayLike) -> FloatArray | None:
        """Minimum-norm f inside the bounds with T f = tau, or None if tau is not attainable."""
        t = np.asarray(tau, dtype=float)
        with np.errstate(over="ignore", invalid="ignore"):
            g0 = self.pinv @ t
            if not np.all(np.isfinite(g0)):
                return None  # far outside any attainable set (a 1e300 pass-through demand)
            resid = np.abs(self.t_mat @ (g0 / self.root_w) - t).max(initial=0.0)
        if resid > 1e-9 * float(np.abs(t).max(initial=0.0)) + 1e-12:
            return None  # outside the range of T: no thrust produces it exactly
        k = self.null.shape[1]
        if k == 0:
            if np.all(g0 >= self.lb) and np.all(g0 <= self.ub):
                return np.asarray(g0 / self.root_w, dtype=float)
            return None
        if k == 1:
            alpha = _interval_alpha(g0, self.null[:, 0], self.lb, self.ub, self.box_scale)
            if alpha is None:
                return None
            return np.asarray((g0 + alpha * self.null[:, 0]) / self.root_w, dtype=float)
        # N z <= ub - g0 and N z >= lb - g0, written as G z >= h on the box's scale.
        g_mat = np.vstack([-self.null, self.null])
        h_vec = np.concatenate([g0 - self.ub, self.lb - g0]) / self.box_scale
        z = least_distance(g_mat, h_vec)
        if z is None:
            return None
        return np.asarray((g0 + self.null @ (z * self.box_scale)) / self.root_w, dtype=float)


def _interval_alpha(g0: FloatArray, nv: FloatArray, lb: FloatArray, ub: FloatArray,
                    box_scale: float) -> float | None:
    """Coefficient of the null vector nearest 0 keeping g0 + alpha·n inside [lb, ub]."""
    lo, hi = -np.inf, np.inf
    for g, v, low, up in zip(g0.tolist(), nv.tolist(), lb.tolist(), ub.tolist(), strict=True):
        if abs(v) <= 1e-15:
            if not low <= g <= up:
                return None
            continue
        a, b = (low - g) / v, (up - g) / v
        if a > b:
            a, b = b, a
        lo, hi = max(lo, a), min(hi, b)
    if lo > hi:
        if lo - hi > 1e-9 * box_scale:
            return None
        return 0.5 * (lo + hi)
    return float(min(max(0.0, lo), hi))
