"""One held axis (depth or heading): hold a target, follow a stick rate, settle, capture.

Phases, after ArduSub's ALT_HOLD yaw handling (``ArduSub/mode_althold.cpp``, ``ModeAlthold::run``:
rate while the stick is out, zero rate for 250 ms, then hold the heading reached)::

    RATE    stick out of its band: follow the commanded rate (derivative term on the rate error;
            the integral term learns what holding that rate takes, the drag, from the load it
            carried on entry, e.g. buoyancy)
    SETTLE  stick back: the integral term goes back to that load, and the axis brakes to zero
            rate along a reference decelerating at ``brake_accel``, its inertia times that
            deceleration fed forward; once the rate is below the settle rate, or after the
            settle timeout, the value reached becomes the target
    HOLD    PI-D on the target; a commanded target (:meth:`HoldAxis.set_target`) is reached
            by moving the reference towards it at a bounded rate, with that rate as the
            derivative term's reference, so a step does not wind the integral term up

Capturing after the rate has settled, not at the instant of release, is what keeps the vehicle
from being pulled back to where the stick was let go (the "bounce back" ArduSub's delay avoids).
"""

from __future__ import annotations

import enum
import math

from service.assist.pid import PidAxis, PidTerms

__all__ = ["HoldAxis", "HoldPhase", "wrap_pi"]


def wrap_pi(angle_rad: float) -> float:
    """Angle wrapped into (-pi, pi]."""
    wrapped = math.remainder(angle_rad, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


class HoldPhase(enum.Enum):
    """Where a held axis is in its stick cycle."""

    HOLD = "hold"
    RATE = "rate"
    SETTLE = "settle"


class HoldAxis:
    """Target, phase and PI-D of one held axis; ``angular`` wraps the error at ±pi."""

    def __init__(self, pid: PidAxis, *, angular: bool, floor: float | None = None,
                 floor_rate: float = 0.5) -> None:
        """``floor``: no target is held below it (depth: ArduSub's SURFACE_DEPTH, so the hold
        never fights the surface's half-submerged buoyancy); a value captured below it is
        left for the floor at ``floor_rate`` (per s)."""
        self.pid = pid
        self.angular = angular
        self._floor = floor
        self._floor_rate = floor_rate
        self.phase = HoldPhase.HOLD
        self.target: float | None = None  # the reference the loop holds now
        self.goal: float | None = None  # where a commanded target moves the reference to
        self._goal_rate = 0.0
        self._settle_since_s = 0.0
        self._load = 0.0  # the integral term when the stick left its band
        self._brake_rate = 0.0  # the braking reference's rate, SETTLE

    def engage(self, now_s: float, value: float, rate: float, integrator: float,
               settle_rate: float) -> None:
        """Start holding ``value`` (or settle first if still moving), integral term seeded."""
        self.pid.reset(integrator)
        self._capture(value)
        self.phase = HoldPhase.HOLD
        if abs(rate) > settle_rate:
            self.phase, self._settle_since_s = HoldPhase.SETTLE, now_s

    def release(self) -> None:
        """The axis is no longer controlled: forget target and integral term."""
        self.pid.reset(0.0)
        self.target = self.goal = None
        self.phase = HoldPhase.HOLD

    def set_target(self, value: float, rate: float, current: float) -> None:
        """Go to ``value`` and hold it, the reference moving there at ``rate`` (> 0, per s)
        from where it is (from ``current``, the value now, if it was not holding)."""
        self.goal = wrap_pi(value) if self.angular else self._floored(value)
        self._goal_rate = rate
        if self.target is None or self.phase is not HoldPhase.HOLD:
            self.target = current
        self.phase = HoldPhase.HOLD

    def step(self, now_s: float, dt_s: float, value: float, rate: float,
             rate_cmd: float | None, blocked: int, settle_rate: float,
             settle_timeout_s: float, rate_limit: float, *, brake_accel: float = 0.0,
             inertia: float = 0.0) -> PidTerms:
        """One update; ``rate_cmd`` is the stick's rate command, None while it is centred;
        ``rate_limit`` bounds the rate at which a large hold error is closed; ``brake_accel``
        (per s², 0: brake on the derivative term alone) and ``inertia`` (output per unit of
        acceleration) shape the stop after the stick returns."""
        if rate_cmd is not None:
            if self.phase is not HoldPhase.RATE:
                self._load = self.pid.integrator
            self.phase = HoldPhase.RATE
            self._brake_rate = rate
            return self.pid.update(0.0, rate_cmd, rate, dt_s, blocked, integrate=True)
        if self.phase is HoldPhase.RATE:
            self.phase, self._settle_since_s = HoldPhase.SETTLE, now_s
            self.pid.reset(self._load)
        if self.phase is HoldPhase.SETTLE:
            if abs(rate) <= settle_rate or now_s - self._settle_since_s >= settle_timeout_s:
                self.phase = HoldPhase.HOLD
                self._capture(value)
            else:
                return self._brake(dt_s, rate, blocked, brake_accel, inertia)
        if self.target is None or self.goal is None:
            self._capture(value)
        rate_ref = self._move_reference(dt_s)
        assert self.target is not None  # captured above
        error = self.target - value
        if self.angular:
            error = wrap_pi(error)
        # While the reference moves, the error is the lag behind it, not a steady load.
        return self.pid.update(error, rate_ref, rate, dt_s, blocked, integrate=rate_ref == 0.0,
                               rate_limit=rate_limit)

    def set_floor(self, floor: float | None) -> None:
        """A new floor for targets from the next capture or commanded target on."""
        self._floor = floor

    def _floored(self, value: float) -> float:
        return value if self._floor is None or self.angular else max(value, self._floor)

    def _capture(self, value: float) -> None:
        """Hold the value reached; below the floor, the reference leaves for the floor."""
        self.target = value
        self.goal = self._floored(value)
        if self.goal != value:
            self._goal_rate = self._floor_rate

    def _brake(self, dt_s: float, rate: float, blocked: int, brake_accel: float,
               inertia: float) -> PidTerms:
        """SETTLE: track a rate reference decelerating to zero, the deceleration fed forward."""
        if brake_accel <= 0.0:
            return self.pid.update(0.0, 0.0, rate, dt_s, blocked, integrate=False)
        step = brake_accel * dt_s
        ff = 0.0
        if abs(self._brake_rate) > step:
            ff = -math.copysign(inertia * brake_accel, self._brake_rate)
            self._brake_rate -= math.copysign(step, self._brake_rate)
        else:
            self._brake_rate = 0.0
        terms = self.pid.update(0.0, self._brake_rate, rate, dt_s, blocked, integrate=False)
        limit = self.pid.gains.out_max
        out = min(max(terms.output + ff, -limit), limit)
        return PidTerms(out, terms.p, terms.i, terms.d + ff, terms.frozen)

    def _move_reference(self, dt_s: float) -> float:
        """Move the reference towards the goal; the rate it moves at this step."""
        assert self.target is not None and self.goal is not None
        gap = self.goal - self.target
        if self.angular:
            gap = wrap_pi(gap)
        step = self._goal_rate * dt_s
        if abs(gap) <= step or dt_s <= 0.0:
            self.target = self.goal
            return 0.0
        moved = self.target + math.copysign(step, gap)
        self.target = wrap_pi(moved) if self.angular else moved
        return math.copysign(self._goal_rate, gap)
