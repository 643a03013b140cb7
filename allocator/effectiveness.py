"""Effectiveness matrix B: body wrench per unit thrust (Fossen 2011, ch. 11.2, thrust config).

Body frame as in Fossen: x forward, y starboard, z down; wrench order [X, Y, Z, K, M, N]. A
thruster at ``r_b`` (m) pushing along the unit vector ``d_b`` contributes the column
``[d_b; r_b × d_b]`` per newton of thrust.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["effectiveness_matrix", "subsystem_matrix"]

FloatArray = npt.NDArray[np.float64]


def effectiveness_matrix(r_b_m: npt.ArrayLike, d_b: npt.ArrayLike) -> FloatArray:
    """B (6 × n) from thruster positions ``r_b_m`` (n × 3, m) and directions ``d_b`` (n × 3)."""
    r = np.asarray(r_b_m, dtype=float).reshape(-1, 3)
    d = np.asarray(d_b, dtype=float).reshape(-1, 3)
    return np.vstack([d.T, np.cross(r, d).T])


def subsystem_matrix(b: FloatArray, dofs: tuple[int, ...],
                     thrusters: tuple[int, ...]) -> FloatArray:
    """The block T of B that a subsystem controls: rows ``dofs``, columns ``thrusters``."""
    return np.array(b[np.ix_(list(dofs), list(thrusters))], dtype=float)
