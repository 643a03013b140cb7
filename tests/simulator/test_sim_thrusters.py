"""Thrusters: PWM → thrust through the T200 curve, first-order lag, B·f, reversed outputs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from allocator import Allocator, Vehicle
from simulator.thrusters import ThrusterBank

TAU_S = 0.05
DT_S = 0.005


def test_lag_reaches_63_percent_at_one_time_constant(vehicle: Vehicle) -> None:
    bank = ThrusterBank(vehicle, TAU_S)
    pwm = np.full(bank.n, 1750.0)
    target = bank.steady_thrust_n(pwm)
    assert np.all(target > 10.0)
    for _ in range(round(TAU_S / DT_S)):
        bank.step(pwm, DT_S)
    np.testing.assert_allclose(bank.thrust_n, target * (1.0 - math.exp(-1.0)), rtol=1e-9)
    for _ in range(round(10 * TAU_S / DT_S)):
        bank.step(pwm, DT_S)
    np.testing.assert_allclose(bank.thrust_n, target, rtol=1e-4)


def test_zero_time_constant_is_instantaneous(vehicle: Vehicle) -> None:
    bank = ThrusterBank(vehicle, 0.0)
    pwm = np.full(bank.n, 1300.0)
    np.testing.assert_allclose(bank.step(pwm, DT_S), bank.steady_thrust_n(pwm))


def test_steady_thrust_is_the_curve_and_asymmetric(vehicle: Vehicle) -> None:
    bank = ThrusterBank(vehicle, TAU_S)
    v = vehicle.supply_voltage_v
    f_min, f_max = vehicle.curve_table.thrust_range_n(v)
    assert f_min < 0.0 < f_max and abs(f_min) < 0.9 * f_max  # reverse is the weaker side
    forward = bank.steady_thrust_n(np.full(bank.n, float(vehicle.pwm_max_us)))
    reverse = bank.steady_thrust_n(np.full(bank.n, float(vehicle.pwm_min_us)))
    normal = np.array([not t.reversed for t in vehicle.thrusters])
    np.testing.assert_allclose(forward[normal], f_max, rtol=1e-9)
    np.testing.assert_allclose(reverse[normal], f_min, rtol=1e-9)
    np.testing.assert_allclose(bank.steady_thrust_n(np.full(bank.n, 1500.0)), 0.0)
    np.testing.assert_allclose(bank.steady_thrust_n(np.full(bank.n, 1510.0)), 0.0)  # zero band


@pytest.mark.parametrize("f_n", [-35.0, -12.0, -2.0, 0.0, 1.5, 8.0, 25.0, 48.0])
def test_pwm_round_trips_through_the_curve(vehicle: Vehicle, f_n: float) -> None:
    v = vehicle.supply_voltage_v
    pwm = vehicle.curve_table.pwm_from_thrust(np.array([f_n]), v)
    plain = dataclasses.replace(vehicle.thrusters[0], reversed=False)
    bank = ThrusterBank(dataclasses.replace(vehicle, thrusters=(plain,)), TAU_S)
    assert bank.steady_thrust_n(pwm)[0] == pytest.approx(f_n, abs=0.05)


def test_reversed_thruster_pushes_along_d_b_below_neutral(vehicle: Vehicle) -> None:
    plain = dataclasses.replace(vehicle.thrusters[0], reversed=False)
    flipped = dataclasses.replace(vehicle.thrusters[0], reversed=True)
    bank = ThrusterBank(dataclasses.replace(vehicle, thrusters=(plain, flipped)), TAU_S)
    low = bank.steady_thrust_n(np.array([1300.0, 1300.0]))
    high = bank.steady_thrust_n(np.array([1700.0, 1700.0]))
    assert low[0] < 0.0 < low[1] and low[1] == pytest.approx(-low[0])
    assert high[1] < 0.0 < high[0]
    assert high[0] > low[1]  # the reversed thruster's positive thrust is the weaker side


def test_wrench_is_b_times_thrust(vehicle: Vehicle) -> None:
    bank = ThrusterBank(vehicle, 0.0)
    pwm = np.array([1600.0, 1400.0, 1750.0, 1200.0, 1550.0, 1450.0])[: bank.n]
    f = bank.step(pwm, DT_S)
    np.testing.assert_allclose(bank.wrench, vehicle.B @ f)
    assert np.linalg.norm(bank.wrench) > 1.0


@pytest.mark.parametrize(
    "tau", [[20.0, 0, 0, 0, 0, 0], [0, -15.0, 10.0, 0, 0, 2.0], [-30.0, 10.0, -20.0, 0.5, 0, -1.0]]
)
@pytest.mark.parametrize("reversed_index", [None, 0, 5])
def test_allocator_pwm_reproduces_the_allocated_thrust(
    vehicle: Vehicle, tau: list[float], reversed_index: int | None
) -> None:
    if reversed_index is not None:
        thrusters = list(vehicle.thrusters)
        t = thrusters[reversed_index]
        # mounted the other way round: the curve's strong side now pushes against d_b
        thrusters[reversed_index] = dataclasses.replace(
            t, reversed=True, f_max_n=-t.f_min_n, f_min_n=-t.f_max_n)
        vehicle = dataclasses.replace(vehicle, thrusters=tuple(thrusters))
    allocation = Allocator(vehicle).allocate(tau)
    bank = ThrusterBank(vehicle, TAU_S)
    f = bank.steady_thrust_n(allocation.pwm_us.astype(float))
    # integer PWM quantises thrust by at most about one table step near full thrust
    np.testing.assert_allclose(f, allocation.thrust_n, atol=0.6)
    np.testing.assert_allclose(vehicle.B @ f, allocation.tau_achieved, atol=1.2)


def test_bad_time_constant_is_refused(vehicle: Vehicle) -> None:
    with pytest.raises(ValueError, match="time_constant_s"):
        ThrusterBank(vehicle, -0.1)
