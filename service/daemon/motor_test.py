"""Thruster test: MAV_CMD_DO_MOTOR_TEST addressed to the daemon, run through its own output path.

What a ground station's motor-test page sends (QGroundControl, Mission Planner, ``rovalloc web``):
COMMAND_LONG 209 with param1 the motor (our thruster number, 1-based, ArduSub's VECTORED order),
param2 the throttle type, param3 the throttle, param4 the duration (s). Only
MOTOR_TEST_THROTTLE_PERCENT is taken: param3 in [-100, 100] % of the thruster's bound on that
side (forward: f_max, reverse: |f_min|; a negative value is our extension, a stock ground
station sends 0..100). The duration is capped at `MAX_DURATION_S`.

The test is a command like any other: `ThrustControl` sends it through the output mode in force
(so the autopilot script's expiry still guards it) with every other thruster at zero thrust,
inside the allocator's bounds, for the duration and no longer. Refused (DENIED, the reason as
STATUSTEXT) while armed (a failsafe hold is armed too) or the autopilot reports itself armed,
while the daemon is stopping, before the autopilot preflight has passed, or when the request is
malformed. Arming ends a running test at once, as does a second request (which replaces it)
or the daemon stopping.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from allocator import Allocation, Allocator
from allocator.pwm_table import PwmTable
from mavlink_bridge import mavlink2

__all__ = ["MAX_DURATION_S", "MotorTest", "MotorTestRequest"]

MAX_DURATION_S = 2.0
_PERCENT = mavlink2.MOTOR_TEST_THROTTLE_PERCENT


class MotorTestRequest:
    """A parsed DO_MOTOR_TEST: thruster index (0-based), fraction of its bound, duration."""

    def __init__(self, index: int, fraction: float, duration_s: float) -> None:
        self.index = index
        self.fraction = fraction
        self.duration_s = duration_s

    @classmethod
    def parse(cls, msg: Any, n_thrusters: int) -> MotorTestRequest | str:
        """The request in ``msg``, or the reason it is refused (words for the STATUSTEXT)."""
        motor, kind, value, duration = msg.param1, msg.param2, msg.param3, msg.param4
        if not all(math.isfinite(v) for v in (motor, kind, value, duration)):
            return "Thruster test: not a number"
        if motor != int(motor) or not 1 <= motor <= n_thrusters:
            return f"Thruster test: no thruster {motor:g} (1..{n_thrusters})"
        if int(kind) != _PERCENT:
            return "Thruster test: throttle type must be percent"
        if not -100.0 <= value <= 100.0:
            return f"Thruster test: {value:g} % out of [-100, 100]"
        if not duration > 0.0:
            return "Thruster test: duration must be > 0 s"
        return cls(int(motor) - 1, value / 100.0, min(duration, MAX_DURATION_S))


class MotorTest:
    """The test in force, if any: its command and when it ends (monotonic seconds)."""

    def __init__(self) -> None:
        self.command: Allocation | None = None
        self.index = -1
        self.until_s = 0.0
        self.runs = 0
        self.refused = 0

    def active(self, now_s: float) -> bool:
        """A test is commanded at ``now_s``."""
        return self.command is not None and now_s < self.until_s

    def current(self, now_s: float, armed: bool) -> Allocation | None:
        """The test's command while it runs and the vehicle is disarmed; None otherwise (and
        the test is over for good)."""
        if self.command is None:
            return None
        if armed or now_s >= self.until_s:
            self.command = None
            return None
        return self.command

    def start(self, request: MotorTestRequest, allocator: Allocator, now_s: float) -> float:
        """Start (or replace) a test; returns the thrust it commands, N."""
        i = request.index
        side_n = allocator.f_max_n[i] if request.fraction >= 0 else -allocator.f_min_n[i]
        thrust = [0.0] * allocator.vehicle.n_thrusters
        thrust[i] = float(request.fraction * side_n)
        self.command = single_thruster_allocation(allocator, thrust)
        self.index = i
        self.until_s = now_s + request.duration_s
        self.runs += 1
        return thrust[i]

    def stop(self) -> None:
        """End the test in force (if any)."""
        self.command = None

    def status(self, now_s: float) -> dict[str, Any]:
        """The status file's ``motor_test`` field."""
        running = self.active(now_s)
        return {"running": running, "thruster": self.index + 1 if running else None,
                "remaining_s": max(self.until_s - now_s, 0.0) if running else 0.0,
                "runs": self.runs, "refused": self.refused}


def single_thruster_allocation(allocator: Allocator, thrust_n: list[float]) -> Allocation:
    """An `Allocation` of exactly these thrusts (clamped to the allocator's bounds), its PWM
    from the same thruster curve and reversal as the allocator's."""
    vehicle = allocator.vehicle
    f = np.clip(np.asarray(thrust_n, dtype=float), allocator.f_min_n, allocator.f_max_n)
    table = PwmTable(allocator.curve, [t.reversed for t in vehicle.thrusters],
                     vehicle.pwm_min_us, vehicle.pwm_neutral_us, vehicle.pwm_max_us)
    pwm = table.pwm_list(f.tolist())
    neutral = vehicle.pwm_neutral_us
    up, down = vehicle.pwm_max_us - neutral, neutral - vehicle.pwm_min_us
    norm = [(p - neutral) / (up if p >= neutral else down) for p in pwm]
    tau = vehicle.B @ f
    zeros = np.zeros(vehicle.n_thrusters, dtype=bool)
    return Allocation(f, pwm, norm, tau, tau, tau, np.zeros(6), 1.0,
                      tuple(1.0 for _ in vehicle.subsystems), True, zeros, zeros, False)


def answer_motor_test(control: Any, msg: Any, *, preflight_passed: bool,
                      now_s: float) -> tuple[int, str]:
    """Judge and start a DO_MOTOR_TEST on a `ThrustControl`: (MAV_RESULT, text to say)."""
    test: MotorTest = control.motor_test
    request = MotorTestRequest.parse(msg, control.vehicle.n_thrusters)
    reason = None
    if control.arming.armed:
        reason = "Thruster test refused: armed"
    elif control.arming.autopilot_armed:
        reason = "Thruster test refused: the autopilot is armed"
    elif control.stopped:
        reason = "Thruster test refused: stopping"
    elif not preflight_passed:
        reason = "Thruster test refused: autopilot preflight not passed"
    elif isinstance(request, str):
        reason = request
    if reason is not None or isinstance(request, str):
        test.refused += 1
        return mavlink2.MAV_RESULT_DENIED, reason or "Thruster test refused"
    thrust_n = test.start(request, control.allocator, now_s)
    control.drive()
    return (mavlink2.MAV_RESULT_ACCEPTED,
            f"Thruster test: {request.index + 1} at {thrust_n:+.1f} N for "
            f"{request.duration_s:.1f} s")
