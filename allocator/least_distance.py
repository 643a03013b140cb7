"""Least-distance programming: the point of a polytope {z : G z >= h} nearest the origin.

Lawson & Hanson, "Solving Least Squares Problems" (1974), ch. 23: LDP reduces to one
non-negative least-squares problem (their algorithm NNLS, ch. 23.3), which is also what tells an
empty polytope apart. Sizes here are tiny (k <= 8 unknowns, m <= 16 constraints).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["least_distance", "nnls"]

FloatArray = npt.NDArray[np.float64]


def nnls(e_mat: FloatArray, f_vec: FloatArray) -> FloatArray:
    """Minimise ||E u - F|| subject to u >= 0 (Lawson-Hanson active set)."""
    m = e_mat.shape[1]
    passive = np.zeros(m, dtype=bool)
    u = np.zeros(m)
    tol = 10.0 * np.finfo(float).eps * max(float(np.abs(e_mat).sum(axis=0).max()), 1.0) * max(
        e_mat.shape)
    for _ in range(3 * m + 10):
        w = e_mat.T @ (f_vec - e_mat @ u)
        free = ~passive & (w > tol)
        if not free.any():
            break
        passive[int(np.argmax(np.where(free, w, -np.inf)))] = True
        for _inner in range(3 * m + 10):
            idx = np.flatnonzero(passive)
            z = np.linalg.lstsq(e_mat[:, idx], f_vec, rcond=None)[0]
            if np.all(z > tol):
                u = np.zeros(m)
                u[idx] = z
                break
            cur = u[idx]
            neg = z <= tol
            alpha = float(np.min(cur[neg] / (cur[neg] - z[neg])))
            u[idx] = cur + alpha * (z - cur)
            drop = idx[u[idx] <= tol]
            passive[drop] = False
            u[drop] = 0.0
            if not passive.any():
                break
    return u


def least_distance(g_mat: FloatArray, h_vec: FloatArray) -> FloatArray | None:
    """Minimum-norm z with G z >= h, or None when no z satisfies the constraints.

    The caller should scale G and h to order one; infeasibility is judged on that scale.
    """
    k = g_mat.shape[1]
    if np.all(h_vec <= 0.0):
        return np.zeros(k)  # the origin itself is inside
    e_mat = np.vstack([g_mat.T, h_vec[None, :]])
    f_vec = np.zeros(k + 1)
    f_vec[k] = 1.0
    u = nnls(e_mat, f_vec)
    r = e_mat @ u - f_vec
    if float(np.linalg.norm(r)) <= 1e-9 or r[k] >= 0.0:
        return None
    return np.asarray(-r[:k] / r[k], dtype=float)
