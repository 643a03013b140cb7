"""Cross-coupling compensation: later subsystems take out what earlier ones produce in their DOFs.

On the standard frame the horizontal thrusters sit 11 mm below the centre of mass, so sway makes
roll (the K row of B over thrusters 1-4); the vertical subsystem (Z, K) comes second. With the
per-subsystem policy the cancellation is the verticals' fixed part and only the pilot's (Z, K)
is scaled on top of it; with the whole-wrench policy everything shares one scale.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from allocator import (
    Allocator,
    DirectionPolicy,
    Distribution,
    Feasibility,
    Vehicle,
    load_vehicle,
)
from tests.support.vehicles import STANDARD_YAML

K = 3
HORIZONTAL = [0, 1, 2, 3]
VERTICAL = [4, 5]
STANDARD = load_vehicle(STANDARD_YAML)
MODES = [(f, d) for f in Feasibility for d in Distribution]
PER = DirectionPolicy.PER_SUBSYSTEM
COMPENSATED = [Allocator(STANDARD, f, d, compensate_coupling=True, direction_policy=PER)
               for f, d in MODES]
PLAIN = [Allocator(STANDARD, f, d, direction_policy=PER) for f, d in MODES]
moderate = st.floats(min_value=-300.0, max_value=300.0)
wrench = st.lists(st.one_of(moderate, st.just(0.0)), min_size=6, max_size=6)


def test_off_by_default_and_the_frame_couples(standard: Vehicle) -> None:
    assert Allocator(standard).compensate_coupling is False
    assert np.all(standard.B[K, HORIZONTAL] != 0.0)  # otherwise these tests prove nothing
    result = Allocator(standard).allocate([0.0, 30.0, 0.0, 0.0, 0.0, 0.0])
    assert result.tau_achieved[K] != pytest.approx(0.0, abs=1e-3)


# Half the examples ask the verticals for no more than they have (|Z| <= 30 N, |K| <= 1.5 N·m
# beside the horizontals' roll), so that the claims made at a vertical scale of 1 are tested.
within_verticals = st.tuples(moderate, moderate, st.floats(-30.0, 30.0), st.floats(-1.5, 1.5),
                             moderate, moderate).map(list)


def test_compensated_roll_is_what_was_asked_when_verticals_can() -> None:
    checked = {"compensated": 0, "plain": 0, "examples": 0}

    @settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(tau=st.one_of(wrench, within_verticals))
    def check(tau: list[float]) -> None:
        checked["examples"] += 1
        size = max(1.0, max(map(abs, tau)))
        for comp, plain in zip(COMPENSATED, PLAIN, strict=True):
            with_c, without = comp.allocate(tau), plain.allocate(tau)
            b = comp.vehicle.B
            horizontals_k = float(b[K, HORIZONTAL] @ with_c.thrust_n[HORIZONTAL])
            # The horizontal subsystem is first: compensation does not change it.
            np.testing.assert_array_equal(with_c.thrust_n[HORIZONTAL],
                                          without.thrust_n[HORIZONTAL])
            if with_c.subsystem_scales[1] == 1.0:
                checked["compensated"] += 1
                assert with_c.tau_achieved[K] == pytest.approx(tau[K], abs=1e-9 * size)
                assert with_c.tau_feasible[K] == pytest.approx(tau[K], abs=1e-9 * size)
            if without.subsystem_scales[1] == 1.0:
                checked["plain"] += 1
                assert without.tau_achieved[K] - tau[K] == pytest.approx(horizontals_k,
                                                                         abs=1e-9 * size)

    check()
    # six modes per example; the verticals give all of it in well over a third of the cases
    cases = 6 * checked["examples"]
    assert checked["compensated"] >= cases // 3 and checked["plain"] >= cases // 3, (checked, cases)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tau=wrench)
def test_compensation_is_produced_first_and_only_the_demand_is_scaled(tau: list[float]) -> None:
    for alloc in COMPENSATED:
        result = alloc.allocate(tau)
        f = result.thrust_n
        assert np.all(f <= alloc.f_max_n) and np.all(f >= alloc.f_min_n)
        rows = list(alloc.vehicle.subsystems[1].dofs)
        demand = np.array(tau)[rows]
        size = max(1.0, float(np.abs(demand).max()))
        # On this frame the verticals can always cancel the horizontals' roll, so what the
        # vehicle does on (Z, K), coupling included, is the reported scale times the demand:
        # a roll of zero stays zero however hard the verticals saturate.
        assert result.subsystem_scales[1] > 0.0 or not np.any(demand)
        np.testing.assert_allclose(result.tau_achieved[rows], result.subsystem_scales[1] * demand,
                                   rtol=1e-9, atol=1e-9 * size)
        if alloc.feasibility is not Feasibility.NONE:  # (none passes the demand through)
            np.testing.assert_allclose(result.tau_feasible[rows], result.tau_achieved[rows],
                                       rtol=1e-9, atol=1e-9 * size)


def test_compensation_uses_the_verticals_to_cancel_sway_roll(standard: Vehicle) -> None:
    alloc = Allocator(standard, compensate_coupling=True)
    result = alloc.allocate([0.0, 40.0, 0.0, 0.0, 0.0, 0.0])
    assert result.feasible and result.scale == 1.0
    assert result.tau_achieved[K] == pytest.approx(0.0, abs=1e-12)
    assert result.tau_achieved[2] == pytest.approx(0.0, abs=1e-12)
    # Opposite vertical thrusts make a pure roll.
    assert result.thrust_n[4] == pytest.approx(-result.thrust_n[5])
    assert abs(result.thrust_n[4]) > 0.1


@pytest.mark.parametrize("policy", list(DirectionPolicy))
@pytest.mark.parametrize("sway_n", [100.0, -100.0])
def test_full_sway_and_full_climb_keep_a_roll_of_zero(standard: Vehicle, policy: DirectionPolicy,
                                                      sway_n: float) -> None:
    # Sticks (x, y, z, r) = (0, ±1000, 1000, 0) through the daemon's default mapping: full
    # sway (100 N) and full climb (-80 N, past the verticals' 79.8 N of reverse thrust). Before
    # the cancellation was kept first, the verticals' saturation scaled it away: 0.124 N·m.
    alloc = Allocator(standard, compensate_coupling=True, direction_policy=policy)
    uncompensated = Allocator(standard, direction_policy=policy).allocate(
        [0.0, sway_n, -80.0, 0.0, 0.0, 0.0])
    assert abs(uncompensated.tau_achieved[K]) > 0.5  # the coupling is there to be cancelled
    result = alloc.allocate([0.0, sway_n, -80.0, 0.0, 0.0, 0.0])
    assert not result.feasible and min(result.subsystem_scales) < 1.0
    assert abs(result.tau_achieved[K]) <= 1e-9
    assert result.tau_achieved[2] < -60.0  # and the climb is most of what was asked
    assert np.all(result.thrust_n <= alloc.f_max_n) and np.all(result.thrust_n >= alloc.f_min_n)


def test_compensation_that_the_verticals_cannot_give_goes_as_far_as_it_can(
        standard: Vehicle) -> None:
    # Verticals limited to ±1 N: 0.22 N·m of roll at most, less than a full sway makes.
    weak = standard.with_thruster(4, f_min_n=-1.0, f_max_n=1.0).with_thruster(
        5, f_min_n=-1.0, f_max_n=1.0)
    tau = [0.0, 100.0, -10.0, 0.0, 0.0, 0.0]
    plain = Allocator(weak, direction_policy=PER).allocate(tau)
    for feasibility, distribution in MODES:
        alloc = Allocator(weak, feasibility, distribution, compensate_coupling=True,
                          direction_policy=PER)
        result = alloc.allocate(tau)
        assert result.subsystem_scales[1] == 0.0 and not result.feasible
        assert np.all(result.thrust_n <= alloc.f_max_n) and np.all(result.thrust_n >= alloc.f_min_n)
        # All of the verticals' authority goes into the cancellation, none into the heave.
        assert abs(result.tau_achieved[K]) < abs(plain.tau_achieved[K]) - 0.2
        assert result.tau_achieved[2] == pytest.approx(0.0, abs=1e-9)
        assert math.isfinite(result.scale)
