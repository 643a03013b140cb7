"""Many wrenches: each row through the per-call path, the results stacked into arrays.

One allocation path per method: row i of :meth:`Allocator.allocate_batch` *is*
``allocate(tau[i])`` (the same code, not a vectorised twin that has to be kept equal to it).
Rows are read ``CHUNK_ROWS`` at a time, so the Python floats held at once stay few.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from allocator.allocation import Allocation, BatchAllocation

__all__ = ["CHUNK_ROWS", "allocate_rows"]

FloatArray = npt.NDArray[np.float64]
#: Rows turned into Python floats at a time.
CHUNK_ROWS = 4096


def allocate_rows(allocate: Callable[[list[float]], Allocation], tau: FloatArray,
                  b: FloatArray, n_subsystems: int) -> BatchAllocation:
    """``allocate`` on every row of the finite, flushed demands ``tau`` (N × 6), stacked;
    ``b`` is the vehicle's effectiveness matrix (6 × n)."""
    rows, n = tau.shape[0], b.shape[1]
    thrust = np.zeros((rows, n))
    pwm_us = np.zeros((rows, n), dtype=np.int64)
    tau_f = np.zeros((rows, tau.shape[1]))
    scales = np.ones((rows, n_subsystems))
    feasible = np.ones(rows, dtype=bool)
    back = np.zeros(rows, dtype=bool)
    for start in range(0, rows, CHUNK_ROWS):
        for i, row in enumerate(tau[start:start + CHUNK_ROWS].tolist(), start):
            one = allocate(row)
            thrust[i] = one.thrust_n
            pwm_us[i] = one.pwm_list()
            tau_f[i] = one.tau_feasible
            scales[i] = one.subsystem_scales
            feasible[i] = one.feasible
            back[i] = one.bounded_back
    achieved = thrust @ b.T
    scale = scales.min(axis=1, initial=1.0)
    demanded = tau.copy()
    for arr in (thrust, pwm_us, tau_f, scales, feasible, back, achieved, scale, demanded):
        arr.setflags(write=False)
    return BatchAllocation(thrust, pwm_us, demanded, tau_f, achieved, scale, scales, feasible,
                           back)
