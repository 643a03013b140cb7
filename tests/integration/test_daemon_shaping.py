"""Slew limit over the wire: a step stick ramps at SLEW_X, off by default, failsafe still at once.

Measured from the RC_CHANNELS_OVERRIDE frames the autopilot receives (script mode: servo outputs
1..6), timed by their arrival in this process.
"""

from __future__ import annotations

import itertools
import time
from typing import Any

from allocator import Vehicle
from tests.support.procs import MavPeer, expected_allocation, manual_control, thruster_pwm

ARMED: dict[str, Any] = {"arming": {"start_armed": True}, "output": {"rate_hz": 50.0}}
HALF_X = [50.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # x = 500 at the default 100 N full stick
NEUTRAL = [1500] * 6
PILOT_PERIOD_S = 0.02


def _set(gcs: MavPeer, name: str, value: float) -> None:
    gcs.send(gcs.mav.param_set_encode(1, 191, name.encode(), value, 9))
    echo = gcs.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == name)
    assert echo is not None and echo.param_value == value


Frames = list[tuple[float, list[int]]]


def _fly(gcs: MavPeer, autopilot: MavPeer, x: int, duration_s: float) -> Frames:
    """Hold stick x at 50 Hz for `duration_s`; the thruster PWMs received, with their time."""
    out: Frames = []
    end = time.monotonic() + duration_s
    next_send = time.monotonic()
    while (now := time.monotonic()) < end:
        if now >= next_send:
            manual_control(gcs, x=x)
            next_send = now + PILOT_PERIOD_S
        for msg in autopilot._read(max(0.001, next_send - time.monotonic())):
            if msg.get_type() == "RC_CHANNELS_OVERRIDE":
                out.append((time.monotonic(), thruster_pwm(msg)))
    return out


def _step(gcs: MavPeer, autopilot: MavPeer) -> tuple[Frames, float]:
    """Neutral sticks, then a step to half forward: the frames after the step, its time."""
    _fly(gcs, autopilot, 0, 0.5)
    autopilot.drain()
    stepped_at = time.monotonic()
    return _fly(gcs, autopilot, 500, 1.0), stepped_at


def test_a_step_stick_ramps_at_the_slew_limit(
    start: Any, gcs_for: Any, autopilot: Any, vehicle: Vehicle
) -> None:
    daemon = start(ARMED)
    gcs = gcs_for(daemon)
    final = [int(p) for p in expected_allocation(vehicle, HALF_X).pwm_us]
    assert final[0] != 1500

    # off (the default): the first frame that moves is the whole step
    frames, _ = _step(gcs, autopilot)
    moved = [pwm for _, pwm in frames if pwm != NEUTRAL]
    assert moved and moved[0] == final, daemon.log_text()

    # SLEW_X = 2 full stick per second: half stick (50 N) in 0.25 s, through the values between
    _set(gcs, "SLEW_X", 2.0)
    frames, stepped_at = _step(gcs, autopilot)
    first = next(t for t, pwm in frames if pwm != NEUTRAL)
    full = next(t for t, pwm in frames if pwm == final)
    ramp = [pwm[0] for t, pwm in frames if first <= t <= full]
    between = [p for p in ramp if p not in (1500, final[0])]
    print(f"ramp: {full - first:.3f} s over {len(ramp)} frames (0.25 s at SLEW_X = 2), "
          f"first off neutral {first - stepped_at:.3f} s after the step")
    assert 0.25 - 3 * PILOT_PERIOD_S <= full - first <= 0.25 + 3 * PILOT_PERIOD_S
    assert len(between) >= 5
    steps = [b - a for a, b in itertools.pairwise(ramp)]
    assert all(d >= 0 for d in steps) or all(d <= 0 for d in steps)  # monotonic
    assert all(pwm == final for t, pwm in frames if t > full)  # held there: no overshoot

    # the failsafe is not slewed: from the full demand straight to neutral, no frame between
    manual_control(gcs, x=500)
    autopilot.drain()
    after = autopilot.collect(1.6, "RC_CHANNELS_OVERRIDE")  # FS_TIMEOUT 1 s
    pwms = [thruster_pwm(m) for m in after]
    assert pwms and pwms[-1] == NEUTRAL, daemon.log_text()
    assert all(p in (final, NEUTRAL) for p in pwms), pwms
    first_neutral = pwms.index(NEUTRAL)
    assert all(p == NEUTRAL for p in pwms[first_neutral:])

    # back from the failsafe: the demand ramps up from zero again, not from the one before
    frames = _fly(gcs, autopilot, 500, 0.6)
    moved = [pwm for _, pwm in frames if pwm != NEUTRAL]
    assert moved and moved[0] != final and moved[-1] == final
