"""allocate_batch: the vectorised path gives allocate()'s answers row by row, same guarantees."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from allocator import (
    Allocator,
    AllocatorError,
    DirectionPolicy,
    Distribution,
    Feasibility,
    Vehicle,
    load_vehicle,
)
from allocator.allocator import FLUSH_TO_ZERO
from allocator.batch import CHUNK_ROWS
from tests.allocator.oracle import random_wrenches, wrench_of
from tests.support.vehicles import HEAVY_YAML, STANDARD_YAML

MODES = list(itertools.product(Feasibility, Distribution))


def _edge_rows() -> np.ndarray:
    """Zero, single axes, huge and tiny magnitudes, a flushed component."""
    return np.vstack([np.zeros((1, 6)), np.eye(6) * 1e300, -np.eye(6) * 1e-3, np.eye(6) * 400.0,
                      [[1e-250, 5.0, 0.0, 0.0, 0.0, 1.0]]])


def _assert_rows_match(alloc: Allocator, tau: np.ndarray) -> None:
    batch = alloc.allocate_batch(tau)
    assert len(batch) == tau.shape[0]
    for i, row in enumerate(tau):
        one = alloc.allocate(row)
        for name in ("thrust_n", "tau_demanded", "tau_feasible", "tau_achieved"):
            want, got = getattr(one, name), getattr(batch, name)[i]
            np.testing.assert_allclose(got, want, rtol=1e-12,
                                       atol=1e-12 * max(1.0, float(np.abs(want).max())),
                                       err_msg=f"{name} row {i}")
        np.testing.assert_array_equal(batch.pwm_us[i], one.pwm_us)
        np.testing.assert_allclose(batch.subsystem_scales[i], one.subsystem_scales,
                                   rtol=1e-12, atol=1e-12)
        assert batch.scale[i] == pytest.approx(one.scale, rel=1e-12, abs=1e-12)
        assert bool(batch.feasible[i]) == one.feasible, i
        assert bool(batch.bounded_back[i]) == one.bounded_back, i


@pytest.mark.parametrize(("feasibility", "distribution"), MODES)
@pytest.mark.parametrize("vehicle_name", ["standard", "heavy"])
def test_batch_equals_allocate_row_by_row(vehicle_name: str, feasibility: Feasibility,
                                          distribution: Distribution,
                                          request: pytest.FixtureRequest) -> None:
    vehicle: Vehicle = request.getfixturevalue(vehicle_name)
    alloc = Allocator(vehicle, feasibility, distribution)
    rows = 300 if distribution is Distribution.MIN_NORM and vehicle_name == "heavy" else 600
    tau = np.vstack([random_wrenches(np.random.default_rng(31), rows), _edge_rows()])
    _assert_rows_match(alloc, tau)


PER = {"direction_policy": DirectionPolicy.PER_SUBSYSTEM}


@pytest.mark.parametrize("variant", ["disabled_horizontal", "disabled_vertical", "weights",
                                     "coupling", "coupling_garus_pinv", "per_subsystem",
                                     "per_coupling", "per_coupling_garus_pinv",
                                     "per_coupling_none", "per_coupling_disabled_vertical",
                                     "coupling_none_pinv", "coupling_disabled_vertical"])
def test_batch_equals_allocate_for_variants(standard: Vehicle, variant: str) -> None:
    garus_pinv = {"feasibility": Feasibility.GARUS, "distribution": Distribution.PSEUDO_INVERSE}
    coupled = {"compensate_coupling": True}
    one_vertical = {"enabled": [True] * 5 + [False]}
    options: dict[str, dict[str, object]] = {
        "disabled_horizontal": {"enabled": [True, False, True, True, True, True]},
        "disabled_vertical": one_vertical,
        "weights": {"weights": [1, 2, 3, 4, 5, 6]},
        "coupling": coupled,
        "coupling_garus_pinv": coupled | garus_pinv,
        "per_subsystem": PER,
        "per_coupling": coupled | PER,
        "per_coupling_garus_pinv": coupled | garus_pinv | PER,
        "per_coupling_none": coupled | PER | {"feasibility": Feasibility.NONE},
        "per_coupling_disabled_vertical": coupled | PER | one_vertical,
        "coupling_none_pinv": coupled | {"feasibility": Feasibility.NONE,
                                         "distribution": Distribution.PSEUDO_INVERSE},
        "coupling_disabled_vertical": coupled | one_vertical,
    }
    alloc = Allocator(standard, **options[variant])  # type: ignore[arg-type]
    tau = np.vstack([random_wrenches(np.random.default_rng(32), 400), _edge_rows()])
    _assert_rows_match(alloc, tau)


def test_batch_spans_several_chunks_and_keeps_row_order(standard: Vehicle) -> None:
    alloc = Allocator(standard)
    tau = random_wrenches(np.random.default_rng(33), 2 * CHUNK_ROWS + 17)
    batch = alloc.allocate_batch(tau)
    for i in (0, CHUNK_ROWS - 1, CHUNK_ROWS, 2 * CHUNK_ROWS + 16):
        np.testing.assert_allclose(batch.thrust_n[i], alloc.allocate(tau[i]).thrust_n,
                                   rtol=1e-12, atol=1e-12)


def test_batch_rejects_bad_input_and_never_mutates(standard: Vehicle) -> None:
    alloc = Allocator(standard)
    tau = np.ones((5, 6))
    tau[3, 2] = math.nan
    with pytest.raises(AllocatorError, match="row 3"):
        alloc.allocate_batch(tau)
    for bad in (np.ones((4, 5)), np.ones(6), "abc", [[1.0, "x", 0, 0, 0, 0]]):
        with pytest.raises(AllocatorError):
            alloc.allocate_batch(bad)  # type: ignore[arg-type]
    with pytest.raises(AllocatorError, match="row 0"):
        alloc.allocate_batch([[math.inf, 0, 0, 0, 0, 0]])
    tiny = np.array([[1e-250, 10.0, 0, 0, 0, 0]])
    before = tiny.copy()
    result = alloc.allocate_batch(tiny)
    np.testing.assert_array_equal(tiny, before)
    assert result.tau_demanded[0, 0] == 0.0
    assert not result.thrust_n.flags.writeable


def test_empty_batch(standard: Vehicle) -> None:
    result = Allocator(standard).allocate_batch(np.zeros((0, 6)))
    assert len(result) == 0
    assert result.thrust_n.shape == (0, 6) and result.scale.shape == (0,)
    assert result.subsystem_scales.shape == (0, 2)


def _batch_allocators() -> list[Allocator]:
    out = []
    for path in (STANDARD_YAML, HEAVY_YAML):
        vehicle = load_vehicle(path)
        out += [Allocator(vehicle, f, d, direction_policy=p) for f, d in MODES
                for p in DirectionPolicy]
        out += [Allocator(vehicle, compensate_coupling=True, direction_policy=p)
                for p in DirectionPolicy]
    return out


BATCH_ALLOCATORS = _batch_allocators()
finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300)
element = st.one_of(finite, st.floats(min_value=-500.0, max_value=500.0), st.just(0.0))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tau=hnp.arrays(np.float64, st.tuples(st.integers(1, 6), st.just(6)), elements=element))
def test_batch_invariants(tau: np.ndarray) -> None:
    for alloc in BATCH_ALLOCATORS:
        result = alloc.allocate_batch(tau)
        f = result.thrust_n
        assert np.all(f <= alloc.f_max_n) and np.all(f >= alloc.f_min_n)
        # row by row, what the thrusters make by the geometry (not by B), and what the per-call
        # path gives (itself held to the plain-Python reference path in test_reference_path.py)
        thrusters = alloc.vehicle.thrusters
        r_b, d_b = np.array([t.r_b_m for t in thrusters]), np.array([t.d_b for t in thrusters])
        for i in range(len(tau)):
            np.testing.assert_allclose(result.tau_achieved[i], wrench_of(r_b, d_b, f[i]),
                                       rtol=0, atol=1e-9)
        _assert_rows_match(alloc, tau)
        assert np.all((result.scale >= 0.0) & (result.scale <= 1.0))
        assert np.all(result.pwm_us >= alloc.vehicle.pwm_min_us)
        assert np.all(result.pwm_us <= alloc.vehicle.pwm_max_us)
        np.testing.assert_array_equal(result.tau_demanded,
                                      np.where(np.abs(tau) < FLUSH_TO_ZERO, 0.0, tau))
