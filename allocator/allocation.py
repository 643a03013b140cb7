"""The result of one allocation: thrusts, PWM, and what was and was not achieved."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["Allocation"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class Allocation:
    """Thrusts for one demanded wrench and the bookkeeping a controller needs (anti-windup).

    Wrenches are [X, Y, Z, K, M, N] in N and N·m (Fossen body frame). ``tau_achieved`` is B·f
    over all six DOFs, so cross-coupling (e.g. roll from the horizontal thrusters) shows up in
    ``tau_unallocated = tau_demanded - tau_achieved``. ``scale`` is the final fraction of the demand
    produced along its own direction (min over subsystems): the stage-1 scale, times the guard's
    scale-back when stage 2 would have left the bounds (then ``bounded_back`` is set).
    """

    thrust_n: FloatArray
    pwm_us: IntArray
    command_norm: FloatArray
    tau_demanded: FloatArray
    tau_feasible: FloatArray
    tau_achieved: FloatArray
    tau_unallocated: FloatArray
    scale: float
    subsystem_scales: tuple[float, ...]
    feasible: bool
    saturated_upper: BoolArray
    saturated_lower: BoolArray
    bounded_back: bool

    def to_json_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (lists, floats, bools)."""
        return {
            "thrust_n": self.thrust_n.tolist(),
            "pwm_us": self.pwm_us.tolist(),
            "command_norm": self.command_norm.tolist(),
            "tau_demanded": self.tau_demanded.tolist(),
            "tau_feasible": self.tau_feasible.tolist(),
            "tau_achieved": self.tau_achieved.tolist(),
            "tau_unallocated": self.tau_unallocated.tolist(),
            "scale": self.scale,
            "subsystem_scales": list(self.subsystem_scales),
            "feasible": self.feasible,
            "bounded_back": self.bounded_back,
            "saturated": {
                "upper": self.saturated_upper.tolist(),
                "lower": self.saturated_lower.tolist(),
            },
        }
