"""The thruster direction parameters ``MOTn_DIR`` (like ArduSub's ``MOT_n_DIRECTION``)."""

from __future__ import annotations

from collections.abc import Mapping

__all__ = ["DIRECTIONS", "mirrored_bounds", "motor_dir_name"]

DIRECTIONS = {1: "normal", -1: "reversed"}


def motor_dir_name(index: int) -> str:
    """The direction parameter of thruster ``index`` (1-based): ``MOT1_DIR``."""
    return f"MOT{index}_DIR"


def mirrored_bounds(values: Mapping[str, float], dir_name: str) -> dict[str, float]:
    """The bounds of the thruster of direction parameter ``dir_name`` (``MOT3_DIR``) mirrored:
    reversing a thruster turns its forward side (+51.4 N for a T200 at 16 V) against ``d_b``
    and its reverse side (-39.9 N) along it, so THRn_FMAX becomes -THRn_FMIN and back."""
    index = dir_name[3:-4]
    f_max, f_min = values[f"THR{index}_FMAX"], values[f"THR{index}_FMIN"]
    return {f"THR{index}_FMAX": -f_min, f"THR{index}_FMIN": -f_max}
