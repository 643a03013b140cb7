"""Slew limit of the demanded wrench (service.pilot.shaping): rate, both ways, off, reset."""

from __future__ import annotations

import math

import pytest

from service.pilot.shaping import MAX_STEP_S, SlewLimiter

FULL = (100.0, 100.0, 80.0, 4.0, 0.2, 15.0)


def test_off_by_default_passes_the_step_through() -> None:
    slew = SlewLimiter(FULL)
    assert not slew.active
    step = [100.0, 0.0, -80.0, 0.0, 0.0, 15.0]
    assert slew.shape(step, 0.0) == step


def test_a_step_ramps_at_the_set_rate_per_dof() -> None:
    slew = SlewLimiter(FULL)
    slew.set_rate(0, 2.0)  # X: 200 N/s
    slew.set_rate(5, 1.0)  # N: 15 N·m/s
    assert slew.active
    demand = [100.0, 50.0, 0.0, 0.0, 0.0, 15.0]
    out = slew.shape(demand, 10.0)  # the first step after a reset starts at zero
    assert out[0] == 0.0 and out[5] == 0.0
    assert out[1] == 50.0  # Y unlimited: the step at once
    out = slew.shape(demand, 10.1)
    assert out[0] == pytest.approx(20.0) and out[5] == pytest.approx(1.5)
    t = 10.1
    while t < 10.5 - 1e-9:
        t += 0.02
        out = slew.shape(demand, t)
    assert out[0] == pytest.approx(100.0)  # 0.5 s to full stick at 2 per second
    assert out[5] == pytest.approx(7.5)
    down = slew.shape([0.0] * 6, t + 0.1)  # released: ramps down as well
    assert down[0] == pytest.approx(80.0) and down[1] == 0.0


def test_reset_goes_to_zero_at_once_and_a_stall_does_not_jump() -> None:
    slew = SlewLimiter(FULL)
    slew.set_rate(0, 1.0)
    slew.shape([100.0] + [0.0] * 5, 0.0)
    for k in range(1, 60):
        held = slew.shape([100.0] + [0.0] * 5, k * 0.02)[0]
    assert held == pytest.approx(100.0)
    slew.reset()  # neutral (failsafe, disarm): not slewed, and no ramp from the old demand
    assert slew.shape([100.0] + [0.0] * 5, 5.0)[0] == 0.0
    after_stall = slew.shape([100.0] + [0.0] * 5, 25.0)[0]
    assert after_stall == pytest.approx(MAX_STEP_S * 100.0)


def test_turning_the_limit_on_in_flight_starts_from_the_demand_in_force() -> None:
    slew = SlewLimiter(FULL)
    slew.shape([60.0] + [0.0] * 5, 0.0)
    slew.set_rate(0, 1.0)
    assert slew.shape([60.0] + [0.0] * 5, 0.02)[0] == pytest.approx(60.0)


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf])
def test_bad_rates_are_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="slew rate"):
        SlewLimiter(FULL).set_rate(0, bad)
