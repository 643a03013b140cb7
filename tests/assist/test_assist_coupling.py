"""What the assists learn in flight (service.assist.coupling): the horizontals' height error and
the reverse thrust's error in yaw, each estimator on synthetic samples, then in the closed loop
on a plant that is not the vehicle file's."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from service.assist import AssistGains, AssistMode
from service.assist.coupling import BALANCE_MAX, ArmEstimate, YawBalance
from tests.assist.manoeuvres import full_forward, surge_and_sway
from tests.assist.plant_family import case_named

DT = 0.02


def _fly_samples(est: ArmEstimate, arm: float, trim_k: float, trim_m: float, n: int,
                 rng: np.random.Generator, *, force_n: float = 60.0, noise_nm: float = 0.3
                 ) -> None:
    """Steady samples of a vehicle whose horizontals are ``arm`` off the file: the loops
    supply the trims plus the arm's moment of a random horizontal force."""
    for _ in range(n):
        x, y = rng.uniform(-force_n, force_n, 2)
        est.observe(DT, x, y, trim_k + arm * y + rng.normal(0.0, noise_nm),
                    trim_m - arm * x + rng.normal(0.0, noise_nm))


@settings(max_examples=40, deadline=None)
@given(arm=st.floats(-0.1, 0.1), trim_k=st.floats(-3.0, 3.0), trim_m=st.floats(-3.0, 3.0),
       seed=st.integers(0, 2**16))
def test_converges_to_the_arm_and_keeps_the_trims_apart(arm: float, trim_k: float,
                                                        trim_m: float, seed: int) -> None:
    est = ArmEstimate(time_constant_s=30.0, bound_m=0.12)
    _fly_samples(est, arm, trim_k, trim_m, 500, np.random.default_rng(seed))
    assert est.arm_m == pytest.approx(arm, abs=0.004)
    k, m = est.feed_forward(40.0, -30.0)
    assert k == pytest.approx(est.arm_m * -30.0) and m == pytest.approx(-est.arm_m * 40.0)


def test_a_trim_without_horizontal_force_is_not_read_as_an_arm() -> None:
    est = ArmEstimate(time_constant_s=30.0, bound_m=0.12)
    for _ in range(3000):  # a minute of hover with a 2 N·m roll trim (a lateral CG)
        est.observe(DT, 0.5, -0.5, 2.0, -1.0)
    assert est.arm_m == 0.0
    # then forward flight on a vehicle whose file is right: still nothing
    _fly_samples(est, 0.0, 2.0, -1.0, 500, np.random.default_rng(3))
    assert abs(est.arm_m) < 0.003


def test_a_long_hover_does_not_wind_the_estimate_up() -> None:
    est = ArmEstimate(time_constant_s=10.0, bound_m=0.12)
    _fly_samples(est, -0.05, 0.0, 0.0, 500, np.random.default_rng(1))
    for _ in range(30000):  # ten minutes without horizontal force: forgetting, no information
        est.observe(DT, 0.0, 0.0, 0.0, 0.0)
    before = est.arm_m
    # one odd sample (a gust) moves the estimate by no more than the prior allows
    est.observe(DT, 60.0, 0.0, 0.0, 10.0)
    assert abs(est.arm_m - before) < 0.05
    assert before == pytest.approx(-0.05, abs=0.005)


def test_bounded_and_off() -> None:
    est = ArmEstimate(time_constant_s=30.0, bound_m=0.03)
    _fly_samples(est, 0.1, 0.0, 0.0, 500, np.random.default_rng(2))
    assert est.arm_m == pytest.approx(0.03)
    est.configure(0.0, 0.03)  # learning off: forgotten, nothing fed forward
    assert est.arm_m == 0.0 and est.feed_forward(100.0, 100.0) == (0.0, 0.0)
    assert est.observe(DT, 50.0, 50.0, 5.0, 5.0) == 0.0 and est.arm_m == 0.0
    assert est.samples == 0
    # a single row (the standard frame: no pitch loop) learns as well
    est.configure(30.0, 0.12)
    rng = np.random.default_rng(4)
    for _ in range(500):
        y = rng.uniform(-60.0, 60.0)
        est.observe(DT, 20.0, y, 0.5 - 0.011 * y, None)
    assert est.arm_m == pytest.approx(-0.011, abs=0.002)


def test_the_heavy_file_on_sitls_vehicle_learns_its_arm_and_stays_level() -> None:
    """SITL's vectored_6dof vehicle has its horizontals at the centre of mass, the Heavy's
    file 8.5 cm below: the allocator's cancellation of their pitch and roll is then itself the
    disturbance. Forward flight in DEPTH HOLD teaches the error; full surge and sway in
    STABILIZE afterwards stays level. Without learning the same flight tilts over 10°."""
    case = case_named("sitl_heavy")
    tilts = {}
    for learn_s in (30.0, 0.0):
        loop = case.loop(dataclasses.replace(AssistGains(), arm_learn_s=learn_s), pilot_gain=0.5)
        assert full_forward(loop)["left_mode"] == 0.0
        figures = surge_and_sway(loop)
        assert figures["left_mode"] == 0.0
        tilts[learn_s] = max(figures["surge_sway_roll_deg"], figures["surge_sway_pitch_deg"])
        if learn_s:
            assert loop.assist.arm.arm_m == pytest.approx(-0.085, abs=0.01)
            assert loop.assist.mode is AssistMode.STABILIZE
    assert tilts[30.0] <= 2.0
    assert tilts[0.0] > 10.0


def test_where_the_file_is_right_learning_does_no_harm() -> None:
    """On the nominal plant (the vehicle file's own geometry) forward flight teaches nothing;
    the sway in STABILIZE of the buoyant vehicle, rising, teaches its Munk moment (about a
    centimetre, see service.assist.coupling), and a second sway tilts less than the first."""
    loop = case_named("nominal").loop(pilot_gain=0.5)
    full_forward(loop)
    assert loop.assist.arm.samples > 100
    assert abs(loop.assist.arm.arm_m) < 0.001
    first = surge_and_sway(loop)
    assert abs(loop.assist.arm.arm_m) < 0.015
    second = surge_and_sway(loop)
    assert second["surge_sway_roll_deg"] < first["surge_sway_roll_deg"]


def _balance_samples(est: YawBalance, balance: float, trim_n: float, n: int,
                     rng: np.random.Generator, *, noise_nm: float = 0.2) -> None:
    """Steady heading samples of thrusters ``balance`` stronger in reverse than the file: the
    loop supplies the trim less that error's moment, for a random planned reverse moment S."""
    for _ in range(n):
        s = rng.uniform(-6.0, 6.0)
        est.observe(DT, s, trim_n - balance * s + rng.normal(0.0, noise_nm))


@settings(max_examples=40, deadline=None)
@given(balance=st.floats(-0.4, 0.4), trim_n=st.floats(-2.0, 2.0), seed=st.integers(0, 2**16))
def test_the_balance_converges_and_keeps_the_yaw_trim_apart(balance: float, trim_n: float,
                                                            seed: int) -> None:
    est = YawBalance(time_constant_s=30.0)
    # one horizon of steady heading (30 s at 50 Hz): after 10 s the start's prior at 0 still
    # holds a balance of 0.4 about 0.015 short
    _balance_samples(est, balance, trim_n, 1500, np.random.default_rng(seed))
    assert est.balance == pytest.approx(balance, abs=0.015)
    assert est.feed_forward(4.0) == pytest.approx(-est.balance * 4.0)
    assert est.samples == 1500


def test_a_yaw_trim_alone_is_no_balance_and_the_balance_is_bounded_seeded_and_off() -> None:
    est = YawBalance(time_constant_s=30.0)
    for _ in range(3000):  # a minute's hover with a tether's 1.5 N·m in yaw, S below 1 N·m
        est.observe(DT, 0.4, 1.5)
    assert est.balance == 0.0
    _balance_samples(est, 0.9, 0.0, 2000, np.random.default_rng(5))
    assert est.balance == pytest.approx(BALANCE_MAX)
    est.seed(0.29)  # an earlier flight's
    assert est.balance == pytest.approx(0.29)
    est.seed(-3.0)
    assert est.balance == -BALANCE_MAX
    est.seed(float("nan"))  # never from garbage
    assert est.balance == -BALANCE_MAX
    est.configure(0.0)  # learning off: forgotten, nothing fed forward
    assert est.balance == 0.0 and est.feed_forward(5.0) == 0.0
    assert est.observe(DT, 5.0, -2.0) == 0.0 and est.samples == 0


def test_sitls_vehicle_teaches_its_reverse_thrust_and_the_next_diagonal_holds_its_heading(
        ) -> None:
    """SITL's thrusters push as hard in reverse as forward, the file's T200s 22 % less: full
    surge and sway turns the vehicle about 9° the first time. What that flight teaches holds
    the second within 1°; without learning the second turns as far as the first."""
    drifts = {}
    for learn_s in (30.0, 0.0):
        loop = case_named("sitl_ekf").loop(dataclasses.replace(AssistGains(),
                                                               arm_learn_s=learn_s),
                                           pilot_gain=0.5)
        first = surge_and_sway(loop)
        loop.run(3.0)
        second = surge_and_sway(loop)
        assert first["left_mode"] == second["left_mode"] == 0.0
        drifts[learn_s] = (first["surge_sway_heading_drift_deg"],
                           second["surge_sway_heading_drift_deg"])
        if learn_s:
            assert 0.3 <= loop.assist.balance.balance <= BALANCE_MAX
    assert drifts[30.0][0] > 5.0
    assert drifts[30.0][1] <= 1.0
    assert drifts[0.0][1] > 5.0
