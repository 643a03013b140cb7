"""Selectable methods of the two allocation stages."""

from __future__ import annotations

import enum

__all__ = ["Distribution", "Feasibility"]


class Feasibility(enum.Enum):
    """Stage 1: how a demand is judged and scaled along its own direction."""

    GARUS = "garus"  # Garus (2010) octahedron, eqs. (2), (6), (8)
    EXACT = "exact"  # largest scale inside the true attainable set (direct allocation)
    NONE = "none"  # pass through; the final guard still keeps the thrusts inside their bounds


class Distribution(enum.Enum):
    """Stage 2: how an accepted wrench becomes thrusts."""

    PSEUDO_INVERSE = "pinv"  # weighted pseudo-inverse, bounds ignored (then guarded)
    MIN_NORM = "min_norm"  # minimum-norm thrust inside the bounds that produces the wrench exactly
