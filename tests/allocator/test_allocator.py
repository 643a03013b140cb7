"""Allocator behaviour: disabled thrusters, minimum norm, the guard, result bookkeeping."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import minimize, nnls

from allocator import Allocator, AllocatorError, Distribution, Feasibility, Vehicle
from allocator.least_distance import least_distance
from allocator.least_distance import nnls as our_nnls
from tests.allocator.oracle import random_wrenches


@pytest.mark.parametrize("disabled", [0, 2, 4])
@pytest.mark.parametrize("mode", list(Feasibility))
def test_disabled_thruster_gets_exactly_zero(standard: Vehicle, disabled: int,
                                             mode: Feasibility) -> None:
    enabled = [True] * 6
    enabled[disabled] = False
    alloc = Allocator(standard, mode, Distribution.MIN_NORM, enabled=enabled)
    assert alloc.f_min_n[disabled] == 0.0 and alloc.f_max_n[disabled] == 0.0
    for tau in random_wrenches(np.random.default_rng(disabled), 300):
        result = alloc.allocate(tau)
        assert result.thrust_n[disabled] == 0.0
        assert result.pwm_us[disabled] == 1500
        assert np.all(result.thrust_n <= alloc.f_max_n) and np.all(result.thrust_n >= alloc.f_min_n)
        assert not result.saturated_upper[disabled] and not result.saturated_lower[disabled]


def test_disabled_vertical_still_heaves_without_roll(standard: Vehicle) -> None:
    alloc = Allocator(standard, enabled=[True] * 5 + [False])
    # One vertical cannot heave without rolling: a pure heave demand is not attainable at all.
    assert alloc.allocate([0, 0, 10.0, 0, 0, 0]).subsystem_scales[1] == 0.0
    # ...but heave with the matching roll is.
    result = alloc.allocate([0, 0, 10.0, 10.0 * standard.B[3, 4], 0, 0])
    assert result.subsystem_scales[1] == pytest.approx(1.0)
    assert result.thrust_n[4] == pytest.approx(10.0)


def test_min_norm_is_the_minimum_norm_inside_the_box(heavy: Vehicle) -> None:
    alloc = Allocator(heavy, Feasibility.EXACT, Distribution.MIN_NORM)
    t_mat, lo, hi = heavy.B, alloc.f_min_n, alloc.f_max_n
    rng = np.random.default_rng(5)
    compared = optimal = 0
    for tau in random_wrenches(rng, 40):
        result = alloc.allocate(tau)
        target = result.tau_achieved
        ours = result.thrust_n @ result.thrust_n
        ref = minimize(lambda f: f @ f, np.clip(np.linalg.pinv(t_mat) @ target, lo, hi),
                       jac=lambda f: 2 * f, method="SLSQP", bounds=list(zip(lo, hi, strict=True)),
                       constraints=[{"type": "eq", "fun": lambda f, tg=target: t_mat @ f - tg}],
                       options={"ftol": 1e-14, "maxiter": 500})
        # whether SLSQP says it converged or not, a point of the box that makes the same wrench
        # is a candidate: the minimum norm is no larger than its norm
        if (np.all(ref.x >= lo - 1e-9) and np.all(ref.x <= hi + 1e-9)
                and np.allclose(t_mat @ ref.x, target, atol=1e-6)):
            compared += 1
            assert ours <= ref.x @ ref.x * (1 + 1e-6) + 1e-9
        if ref.success:  # and where SLSQP found the optimum, ours is that optimum
            optimal += 1
            assert ours == pytest.approx(ref.fun, rel=1e-6, abs=1e-9)
    # 40 of 40 compared and 31 optima on this seed; SLSQP stops short of "success" on the rest
    # ("positive directional derivative") within 1e-11 N of the wrench
    assert compared == 40 and optimal >= 30


def test_min_norm_inside_equals_pinv_when_pinv_fits(standard: Vehicle) -> None:
    tau = [10.0, -5.0, 3.0, 0.1, 0.0, 1.0]
    a = Allocator(standard, Feasibility.EXACT, Distribution.MIN_NORM).allocate(tau)
    b = Allocator(standard, Feasibility.EXACT, Distribution.PSEUDO_INVERSE).allocate(tau)
    np.testing.assert_allclose(a.thrust_n, b.thrust_n, atol=1e-12)
    assert a.feasible and a.scale == 1.0


def test_garus_pinv_overshoot_is_scaled_back_along_direction(standard: Vehicle) -> None:
    # Centre of gravity 3 cm aft of the thrusters' centre: rows of T no longer orthogonal, so the
    # pseudo-inverse of a Garus-feasible demand can leave the box (allocation-methods.md §1).
    shifted = tuple(dataclasses.replace(t, r_b_m=t.r_b_m + np.array([0.03, 0, 0]))
                    for t in standard.thrusters)
    vehicle = dataclasses.replace(standard, thrusters=shifted)
    alloc = Allocator(vehicle, Feasibility.GARUS, Distribution.PSEUDO_INVERSE)
    flagged = 0
    for tau in random_wrenches(np.random.default_rng(9), 400) * 100:
        result = alloc.allocate(tau)
        assert np.all(result.thrust_n <= alloc.f_max_n) and np.all(result.thrust_n >= alloc.f_min_n)
        if result.bounded_back:
            flagged += 1
            assert result.scale < min(
                Allocator(vehicle, Feasibility.GARUS).allocate(tau).subsystem_scales) + 1e-12
    assert flagged > 20


def test_cross_coupling_is_reported_and_pitch_gets_nothing(standard: Vehicle) -> None:
    result = Allocator(standard).allocate([30.0, 0, 0, 0, 2.0, 0])
    assert result.tau_feasible[4] == 0.0  # M: no subsystem controls it
    assert result.tau_unallocated[4] != 0.0
    np.testing.assert_allclose(result.tau_unallocated, result.tau_demanded - result.tau_achieved)
    assert result.tau_achieved[0] == pytest.approx(30.0)


def test_saturation_flags_and_json(standard: Vehicle) -> None:
    alloc = Allocator(standard)
    result = alloc.allocate([1000.0, 0, 0, 0, 0, 0])
    assert not result.feasible and 0 < result.scale < 1
    assert result.saturated_upper[2] and result.saturated_upper[3]
    assert result.saturated_lower[0] and result.saturated_lower[1]
    doc = result.to_json_dict()
    for key in ("thrust_n", "pwm_us", "command_norm", "tau_demanded", "tau_feasible",
                "tau_achieved", "tau_unallocated", "scale", "feasible", "saturated"):
        assert key in doc
    assert doc["saturated"]["upper"][2] is True
    assert isinstance(doc["pwm_us"][0], int)


def test_neutral(standard: Vehicle) -> None:
    result = Allocator(standard).neutral()
    assert result.thrust_n.tolist() == [0.0] * 6 and result.pwm_us.tolist() == [1500] * 6
    assert result.command_norm.tolist() == [0.0] * 6 and result.scale == 1.0


def test_weights_shift_effort(standard: Vehicle) -> None:
    tau = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    tau[0] = 20.0
    plain = Allocator(standard).allocate(tau)
    heavy_front = Allocator(standard, weights=[10, 10, 1, 1, 1, 1]).allocate(tau)
    assert abs(heavy_front.thrust_n[0]) < abs(plain.thrust_n[0])
    np.testing.assert_allclose(heavy_front.tau_achieved[[0, 1, 5]], [20.0, 0, 0], atol=1e-9)


def test_bad_construction_arguments(standard: Vehicle) -> None:
    with pytest.raises(AllocatorError):
        Allocator(standard, enabled=[True] * 5)
    with pytest.raises(AllocatorError):
        Allocator(standard, weights=[1, 1, 1, 1, 1, -1])
    with pytest.raises(AllocatorError):
        Allocator(standard, supply_voltage_v=25.0)


def test_nnls_and_least_distance_against_scipy() -> None:
    rng = np.random.default_rng(11)
    for _ in range(50):
        e, f = rng.normal(size=(3, 8)), rng.normal(size=3)
        np.testing.assert_allclose(e @ our_nnls(e, f), e @ nnls(e, f)[0], atol=1e-9)
    g = np.vstack([np.eye(2), -np.eye(2)])
    z = least_distance(g, np.array([1.0, 2.0, -5.0, -5.0]))  # x >= 1, y >= 2
    assert z is not None
    np.testing.assert_allclose(z, [1.0, 2.0], atol=1e-12)
    assert least_distance(g, np.array([1.0, 0.0, -0.5, -5.0])) is None  # x >= 1 and x <= 0.5
