"""Invariants for any finite wrench and any mode (hypothesis)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from allocator import (
    Allocator,
    AllocatorError,
    DirectionPolicy,
    Distribution,
    Feasibility,
    Vehicle,
)
from allocator.allocator import FLUSH_TO_ZERO
from tests.allocator.oracle import wrench_of
from tests.support.vehicles import HEAVY_YAML, STANDARD_YAML

MODES = list(itertools.product(Feasibility, Distribution))
finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300)
moderate = st.floats(min_value=-500.0, max_value=500.0)
wrench = st.lists(st.one_of(finite, moderate, st.just(0.0)), min_size=6, max_size=6)


def _allocators() -> list[Allocator]:
    from allocator import load_vehicle
    return [Allocator(load_vehicle(p), f, d, direction_policy=policy)
            for p in (STANDARD_YAML, HEAVY_YAML) for f, d in MODES for policy in DirectionPolicy]


ALLOCATORS = _allocators()


def _check(alloc: Allocator, tau: list[float]) -> None:
    result = alloc.allocate(tau)
    f = result.thrust_n
    assert np.all(f <= alloc.f_max_n) and np.all(f >= alloc.f_min_n)
    # the wrench reported is the one the thrusters make, by the geometry and not by B
    thrusters = alloc.vehicle.thrusters
    geometric = wrench_of(np.array([t.r_b_m for t in thrusters]),
                          np.array([t.d_b for t in thrusters]), f)
    np.testing.assert_allclose(result.tau_achieved, geometric, rtol=0, atol=1e-9)
    assert 0.0 <= result.scale <= 1.0
    tau_arr = result.tau_demanded
    np.testing.assert_array_equal(tau_arr, [0.0 if abs(x) < FLUSH_TO_ZERO else x for x in tau])
    for k, sub in enumerate(alloc.vehicle.subsystems):
        scale = result.subsystem_scales[k]
        demand = tau_arr[list(sub.dofs)]
        if scale <= 0.0 or not np.any(demand):
            continue
        if scale * float(np.abs(demand).max()) < FLUSH_TO_ZERO:
            # One scale for a 1e-33 N surge and a 1e291 N·m roll: the surge it keeps is far
            # below anything a thruster resolves (it underflows to 0 N), like a flushed input.
            assert alloc.direction_policy is DirectionPolicy.WHOLE_WRENCH
            continue
        produced = alloc.vehicle.subsystem_matrix(k) @ f[list(sub.thrusters)]
        # Compare directions on the unit-max scale so that 1e300 demands do not overflow.
        u = demand / np.abs(demand).max()
        p = produced / max(np.abs(produced).max(), 1e-300)
        cosine = float(u @ p) / (np.linalg.norm(u) * np.linalg.norm(p))
        assert cosine >= 1.0 - 1e-9, (tau, k, cosine)
        # and as much of it as the reported scale says, on the subsystem's own thrusters
        wanted = scale * demand
        size = float(np.abs(wanted).max())
        np.testing.assert_allclose(produced / size, wanted / size, rtol=0, atol=1e-9)
        if alloc.direction_policy is DirectionPolicy.WHOLE_WRENCH:
            assert scale == pytest.approx(result.scale, rel=1e-12, abs=0.0)
    assert result.pwm_us.min() >= alloc.vehicle.pwm_min_us
    assert result.pwm_us.max() <= alloc.vehicle.pwm_max_us


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tau=wrench)
def test_invariants_every_mode(tau: list[float]) -> None:
    for alloc in ALLOCATORS:
        _check(alloc, tau)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("position", [0, 5])
def test_nan_and_inf_raise(bad: float, position: int) -> None:
    tau = [1.0] * 6
    tau[position] = bad
    for alloc in ALLOCATORS:
        with pytest.raises(AllocatorError):
            alloc.allocate(tau)


@pytest.mark.parametrize("bad", [[1.0] * 5, [1.0] * 7, "123456", [[1.0, 2.0]] * 3 + [[1.0]],
                                 ["a"] * 6])
def test_malformed_wrench_raises(bad: object, standard: Vehicle) -> None:
    with pytest.raises(AllocatorError):
        Allocator(standard).allocate(bad)  # type: ignore[arg-type]
