"""The slew-limit parameters ``SLEW_X`` .. ``SLEW_N`` (`service.pilot.shaping`)."""

from __future__ import annotations

from collections.abc import Mapping

from service.params.effect import Effect
from service.params.registry import ParamSpec
from service.pilot.shaping import SlewLimiter

__all__ = ["SLEW_NAMES", "SLEW_RATE_MAX_PER_S", "apply_slew", "slew_param_specs"]

SLEW_NAMES = ("SLEW_X", "SLEW_Y", "SLEW_Z", "SLEW_K", "SLEW_M", "SLEW_N")
SLEW_RATE_MAX_PER_S = 50.0
"""Fastest limit, full stick per second (20 ms from rest to full stick: one 50 Hz frame)."""


def slew_param_specs() -> list[ParamSpec]:
    """One per DOF, default 0 (off)."""
    return [ParamSpec(name, 0.0, 0.0, SLEW_RATE_MAX_PER_S,
                      f"Slew limit of the {dof} demand (0 off), full sticks/s",
                      effect=Effect.SHAPING)
            for name, dof in zip(SLEW_NAMES, "XYZKMN", strict=True)]


def apply_slew(limiter: SlewLimiter, values: Mapping[str, float]) -> None:
    """Copy the slew parameters from ``values`` into the live limiter."""
    for dof, name in enumerate(SLEW_NAMES):
        limiter.set_rate(dof, values[name])
