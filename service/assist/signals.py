"""What goes into and comes out of one assist cycle: the pilot's sticks, normalised, and the
controller's output (:class:`service.assist.controller.AssistController`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from service.assist.guard import GuardAxis
from service.assist.modes import AssistMode

__all__ = ["AssistOutput", "PilotSticks", "shaped"]

_AXIS_ABSENT = 32767  # MANUAL_CONTROL: INT16_MAX = axis not present


@dataclass(frozen=True)
class PilotSticks:
    """Normalised sticks in [-1, 1]: forward, lateral, throttle (+1 full up), yaw (+ right),
    roll and pitch (the MANUAL_CONTROL extensions, 0 when absent)."""

    forward: float = 0.0
    lateral: float = 0.0
    throttle: float = 0.0
    yaw: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0

    @classmethod
    def from_manual_control(cls, x: int, y: int, z: int, r: int, s: int = 0, t: int = 0,
                            enabled_extensions: int = 0, *, symmetric_z: bool = False
                            ) -> PilotSticks:
        """From raw MANUAL_CONTROL axes (z 0..1000 with 500 neutral, or ±1000 if symmetric)."""
        def axis(v: int, centre: float, half: float) -> float:
            return 0.0 if v == _AXIS_ABSENT else min(max((v - centre) / half, -1.0), 1.0)
        return cls(axis(x, 0, 1000.0), axis(y, 0, 1000.0),
                   axis(z, 0, 1000.0) if symmetric_z else axis(z, 500, 500.0),
                   axis(r, 0, 1000.0),
                   axis(t, 0, 1000.0) if enabled_extensions & 0x02 else 0.0,
                   axis(s, 0, 1000.0) if enabled_extensions & 0x01 else 0.0)


@dataclass(frozen=True)
class AssistOutput:
    """One cycle's result; ``tau_correction`` (N, N·m) is added to the pilot's wrench."""

    mode: AssistMode
    tau_correction: tuple[float, ...]
    events: tuple[str, ...]  # status texts to send (STATUSTEXT), oldest first
    depth_target_m: float | None  # the depth held or being gone to (None: pilot's rate, settling)
    heading_target_rad: float | None
    integrators: tuple[float, float, float, float]  # depth (N), roll, pitch, yaw (N·m)
    frozen: tuple[bool, bool, bool, bool]  # that integrator was held at a saturation
    blocked: tuple[int, ...]  # per DOF, from the feedback (see service.assist.saturation)
    guard_tripped: GuardAxis | None = None  # the oscillation trip in force (service.assist.guard)


def shaped(stick: float, band: float) -> float:
    """Stick beyond its band, rescaled so full stick stays 1 (0 inside the band)."""
    magnitude = (abs(stick) - band) / (1.0 - band)
    return 0.0 if magnitude <= 0.0 else math.copysign(min(magnitude, 1.0), stick)
