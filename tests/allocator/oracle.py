"""scipy's linprog as the oracle for the exact attainable-set scale (tests only)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.optimize import linprog


def linprog_scale(t_mat: npt.NDArray[np.float64], tau: npt.NDArray[np.float64],
                  lb: npt.NDArray[np.float64], ub: npt.NDArray[np.float64],
                  fixed: npt.NDArray[np.float64] | None = None) -> float:
    """max s in [0, 1] subject to T f = fixed + s·tau (fixed = 0 by default), lb <= f <= ub."""
    d, n = t_mat.shape
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    a_eq = np.hstack([t_mat, -tau.reshape(d, 1)])
    b_eq = np.zeros(d) if fixed is None else np.asarray(fixed, dtype=float)
    bounds = [(float(a), float(b)) for a, b in zip(lb, ub, strict=True)] + [(0.0, 1.0)]
    res = linprog(cost, A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs",
                  options={"primal_feasibility_tolerance": 1e-10,
                           "dual_feasibility_tolerance": 1e-10})
    assert res.status == 0, res.message
    return float(res.x[-1])


def random_wrenches(rng: np.random.Generator, count: int) -> npt.NDArray[np.float64]:
    """Directions with some exact zeros (X = 0, single axes) and magnitudes over 5 decades."""
    tau = rng.normal(size=(count, 6)) * np.array([60, 60, 60, 8, 8, 12])
    tau[rng.random((count, 6)) < 0.25] = 0.0
    return np.asarray(tau * 10.0 ** rng.uniform(-2, 3, size=(count, 1)), dtype=float)


def wrench_of(r_b_m: npt.NDArray[np.float64], d_b: npt.NDArray[np.float64],
              thrust_n: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The body wrench [X, Y, Z, K, M, N] of thrusts f_j (N) pushing along d_j at r_j (m), summed
    thruster by thruster with the moment r × d written out (Fossen 2011, ch. 11.2): no B."""
    tau = np.zeros(6)
    for r, d, f in zip(np.asarray(r_b_m, float), np.asarray(d_b, float),
                       np.asarray(thrust_n, float), strict=True):
        force = f * d
        tau[:3] += force
        tau[3] += r[1] * force[2] - r[2] * force[1]
        tau[4] += r[2] * force[0] - r[0] * force[2]
        tau[5] += r[0] * force[1] - r[1] * force[0]
    return tau
