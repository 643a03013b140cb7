"""Slew limit of the daemon on simulated time: a step stick ramps at SLEW_X, off by default, the
failsafe still at once.

The daemon in this process on a virtual-time loop (`tests.support.sim_daemon`), measured from
the RC_CHANNELS_OVERRIDE frames the ArduSub stand-in receives (script mode: servo outputs
1..6), each dated by its arrival on the daemon's own clock. The ramp's length and the
failsafe's moment are therefore the daemon's, to a pilot period, not this machine's scheduling
(as a real process in tests/integration it was ±3 pilot periods).
"""

from __future__ import annotations

import itertools
from typing import Any

from tests.support.procs import MavPeer, expected_allocation, manual_control
from tests.support.sim_daemon import SimDaemon

ARMED: dict[str, Any] = {"arming": {"start_armed": True}, "output": {"rate_hz": 50.0}}
HALF_X = [50.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # x = 500 at the default 100 N full stick
NEUTRAL = [1500] * 6
PILOT_PERIOD_S = 0.02
OUTPUT_PERIOD_S = 0.02
FS_TIMEOUT_S = 1.0  # BASE_CONFIG
EXACT_S = 1e-6

Frames = list[tuple[float, list[int]]]


def _set(gcs: MavPeer, name: str, value: float) -> None:
    gcs.send(gcs.mav.param_set_encode(1, 191, name.encode(), value, 9))
    echo = gcs.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == name)
    assert echo is not None and echo.param_value == value


def _fly(sim: SimDaemon, gcs: MavPeer, x: int, duration_s: float) -> Frames:
    """Hold stick x at 50 Hz (the first frame now) for `duration_s`; the thruster PWMs
    received meanwhile, with their arrival time."""
    t0 = sim.now()
    manual_control(gcs, x=x)
    with sim.every(PILOT_PERIOD_S, lambda: manual_control(gcs, x=x)):
        sim.run_for(duration_s)
    return [(t, list(pwm)) for t, pwm in sim.autopilot.outputs.between(t0, sim.now())]


def _step(sim: SimDaemon, gcs: MavPeer) -> tuple[Frames, float]:
    """Neutral sticks, then a step to half forward: the frames after the step, its time."""
    _fly(sim, gcs, 0, 0.5)
    stepped_at = sim.now()
    return _fly(sim, gcs, 500, 1.0), stepped_at


def test_a_step_stick_ramps_at_the_slew_limit(sim: SimDaemon) -> None:
    sim.start(ARMED)
    assert sim.vehicle is not None
    gcs = sim.gcs()
    final = [int(p) for p in expected_allocation(sim.vehicle, HALF_X).pwm_us]
    assert final[0] != 1500

    # off (the default): the first frame that moves is the whole step, sent at once
    frames, stepped_at = _step(sim, gcs)
    moved = [(t, pwm) for t, pwm in frames if pwm != NEUTRAL]
    assert moved and moved[0][1] == final, sim.log_text()
    assert moved[0][0] - stepped_at < EXACT_S

    # SLEW_X = 2 full stick per second: half stick (50 N) in 0.25 s, through the values between
    _set(gcs, "SLEW_X", 2.0)
    frames, stepped_at = _step(sim, gcs)
    first = next(t for t, pwm in frames if pwm != NEUTRAL)
    full = next(t for t, pwm in frames if pwm == final)
    ramp = [pwm[0] for t, pwm in frames if first <= t <= full]
    between = [p for p in ramp if p not in (1500, final[0])]
    # the ramp leaves neutral with the first pilot frames (its first newtons may round to 1500)
    # and reaches the half stick 0.25 s after the step, to a pilot period
    assert first - stepped_at <= PILOT_PERIOD_S + EXACT_S
    assert 0.25 - EXACT_S <= full - stepped_at <= 0.25 + PILOT_PERIOD_S + EXACT_S
    assert len(between) >= 10  # a frame at least every pilot period on the way
    steps = [b - a for a, b in itertools.pairwise(ramp)]
    assert all(d >= 0 for d in steps) or all(d <= 0 for d in steps)  # monotonic
    assert all(pwm == final for t, pwm in frames if t > full)  # held there: no overshoot

    # the failsafe is not slewed: from the full demand straight to neutral, no frame between,
    # FS_TIMEOUT after the last input (to an output period)
    manual_control(gcs, x=500)
    last_input_s = sim.now()
    sim.run_for(1.6)
    after = sim.autopilot.outputs.between(last_input_s, sim.now())
    pwms = [list(pwm) for _, pwm in after]
    assert pwms and pwms[-1] == NEUTRAL, sim.log_text()
    assert all(p in (final, NEUTRAL) for p in pwms), pwms
    first_neutral = pwms.index(NEUTRAL)
    assert all(p == NEUTRAL for p in pwms[first_neutral:])
    went_neutral_after_s = after[first_neutral][0] - last_input_s
    assert FS_TIMEOUT_S <= went_neutral_after_s <= FS_TIMEOUT_S + OUTPUT_PERIOD_S + EXACT_S

    # back from the failsafe: the demand ramps up from zero again, not from the one before
    frames = _fly(sim, gcs, 500, 0.6)
    moved_pwms = [pwm for _, pwm in frames if pwm != NEUTRAL]
    assert moved_pwms and moved_pwms[0] != final and moved_pwms[-1] == final
