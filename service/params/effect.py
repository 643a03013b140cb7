"""What a change of a parameter touches in the daemon: declared with each parameter
(`service.params.registry.ParamSpec.effect`), read by `ThrustControl` to act on a change."""

from __future__ import annotations

import enum

__all__ = ["Effect"]


class Effect(enum.Enum):
    """What a parameter change touches."""

    PILOT = "pilot"  # stick mapping: applied to the PilotMapper at once
    FAILSAFE = "failsafe"  # failsafe timeout and action: read by the output loop
    SHAPING = "shaping"  # slew limits: applied to the SlewLimiter at once
    OUTPUT_RATE = "output_rate"  # output refresh period
    ALLOCATOR = "allocator"  # needs a new Allocator
    MOTOR_DIRECTION = "motor_direction"  # MOTn_DIR: the thruster's bounds mirrored, a new Allocator
    ASSIST = "assist"  # pilot assist mode and gains: applied to the assists at once
    BATTERY = "battery"  # battery following: the follower's settings (a rebuild if it moves)
