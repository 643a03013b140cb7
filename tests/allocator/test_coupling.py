"""Cross-coupling compensation: later subsystems take out what earlier ones produce in their DOFs.

On the standard frame the horizontal thrusters sit 11 mm below the centre of mass, so sway makes
roll (the K row of B over thrusters 1-4); the vertical subsystem (Z, K) comes second.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from allocator import Allocator, Distribution, Feasibility, Vehicle, load_vehicle
from tests.allocator.conftest import STANDARD_YAML

K = 3
HORIZONTAL = [0, 1, 2, 3]
VERTICAL = [4, 5]
STANDARD = load_vehicle(STANDARD_YAML)
MODES = [(f, d) for f in Feasibility for d in Distribution]
COMPENSATED = [Allocator(STANDARD, f, d, compensate_coupling=True) for f, d in MODES]
PLAIN = [Allocator(STANDARD, f, d) for f, d in MODES]
moderate = st.floats(min_value=-300.0, max_value=300.0)
wrench = st.lists(st.one_of(moderate, st.just(0.0)), min_size=6, max_size=6)


def test_off_by_default_and_the_frame_couples(standard: Vehicle) -> None:
    assert Allocator(standard).compensate_coupling is False
    assert np.all(standard.B[K, HORIZONTAL] != 0.0)  # otherwise these tests prove nothing
    result = Allocator(standard).allocate([0.0, 30.0, 0.0, 0.0, 0.0, 0.0])
    assert result.tau_achieved[K] != pytest.approx(0.0, abs=1e-3)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tau=wrench)
def test_compensated_roll_is_what_was_asked_when_verticals_can(tau: list[float]) -> None:
    size = max(1.0, max(map(abs, tau)))
    for comp, plain in zip(COMPENSATED, PLAIN, strict=True):
        with_c, without = comp.allocate(tau), plain.allocate(tau)
        b = comp.vehicle.B
        horizontals_k = float(b[K, HORIZONTAL] @ with_c.thrust_n[HORIZONTAL])
        # The horizontal subsystem is first: compensation does not change it.
        np.testing.assert_array_equal(with_c.thrust_n[HORIZONTAL], without.thrust_n[HORIZONTAL])
        if with_c.subsystem_scales[1] == 1.0:
            assert with_c.tau_achieved[K] == pytest.approx(tau[K], abs=1e-9 * size)
            assert with_c.tau_feasible[K] == pytest.approx(tau[K], abs=1e-9 * size)
        if without.subsystem_scales[1] == 1.0:
            assert without.tau_achieved[K] - tau[K] == pytest.approx(horizontals_k,
                                                                     abs=1e-9 * size)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tau=wrench)
def test_compensated_subsystem_keeps_the_direction_of_its_compensated_demand(
        tau: list[float]) -> None:
    for alloc in COMPENSATED:
        result = alloc.allocate(tau)
        f = result.thrust_n
        assert np.all(f <= alloc.f_max_n) and np.all(f >= alloc.f_min_n)
        b = alloc.vehicle.B
        rows = list(alloc.vehicle.subsystems[1].dofs)
        demand = np.array(tau)[rows] - b[np.ix_(rows, HORIZONTAL)] @ f[HORIZONTAL]
        produced = b[np.ix_(rows, VERTICAL)] @ f[VERTICAL]
        scale = result.subsystem_scales[1]
        if not np.any(np.abs(demand) > 1e-9):
            continue
        # T_v f_v = scale · compensated demand: its direction, scaled by the reported scale.
        np.testing.assert_allclose(produced, scale * demand, rtol=1e-9,
                                   atol=1e-9 * float(np.abs(demand).max()))


def test_compensation_uses_the_verticals_to_cancel_sway_roll(standard: Vehicle) -> None:
    alloc = Allocator(standard, compensate_coupling=True)
    result = alloc.allocate([0.0, 40.0, 0.0, 0.0, 0.0, 0.0])
    assert result.feasible and result.scale == 1.0
    assert result.tau_achieved[K] == pytest.approx(0.0, abs=1e-12)
    assert result.tau_achieved[2] == pytest.approx(0.0, abs=1e-12)
    # Opposite vertical thrusts make a pure roll.
    assert result.thrust_n[4] == pytest.approx(-result.thrust_n[5])
    assert abs(result.thrust_n[4]) > 0.1


def test_compensation_that_the_verticals_cannot_give_is_scaled_on_its_own_direction(
        standard: Vehicle) -> None:
    # Full heave plus full sway: the compensated (Z, K) demand is outside the verticals' set.
    alloc = Allocator(standard, Feasibility.EXACT, Distribution.MIN_NORM,
                      compensate_coupling=True)
    heave_max = float(alloc.f_max_n[4] + alloc.f_max_n[5])
    result = alloc.allocate([0.0, 150.0, heave_max, 0.0, 0.0, 0.0])
    assert result.subsystem_scales[1] < 1.0 and not result.feasible
    assert math.isfinite(result.scale)
    assert np.all(result.thrust_n <= alloc.f_max_n) and np.all(result.thrust_n >= alloc.f_min_n)
