"""The generated per-call path, the lazily built Allocation and the PWM tables."""

from __future__ import annotations

import copy as copy_module
import dataclasses
import json
import pickle

import numpy as np
import pytest

from allocator import (
    Allocation,
    Allocator,
    AllocatorError,
    DirectionPolicy,
    Distribution,
    Feasibility,
    Vehicle,
)
from allocator.pwm_table import PwmTable
from allocator.subsystem import SubsystemSolver
from allocator.thruster_curve import ZERO_THRUST_N
from tests.allocator.oracle import random_wrenches

FIELDS = ("thrust_n", "pwm_us", "command_norm", "tau_demanded", "tau_feasible", "tau_achieved",
          "tau_unallocated", "scale", "subsystem_scales", "feasible", "saturated_upper",
          "saturated_lower", "bounded_back")


@pytest.mark.parametrize(("feasibility", "distribution"),
                         [(f, d) for f in Feasibility for d in Distribution])
def test_allocate_is_the_subsystem_solvers_put_together(standard: Vehicle,
                                                        feasibility: Feasibility,
                                                        distribution: Distribution) -> None:
    alloc = Allocator(standard, feasibility, distribution,
                      direction_policy=DirectionPolicy.PER_SUBSYSTEM)
    for tau in random_wrenches(np.random.default_rng(41), 300):
        result = alloc.allocate(tau)
        for solver, sub, scale in zip(alloc.subsystem_solvers, standard.subsystems,
                                      result.subsystem_scales, strict=True):
            ans = solver.solve(tau[list(sub.dofs)].tolist())
            assert result.thrust_n[list(sub.thrusters)].tolist() == ans.thrust_n
            assert result.tau_feasible[list(sub.dofs)].tolist() == ans.tau_feasible
            assert scale == ans.scale


def test_every_input_form_gives_the_same_answer(standard: Vehicle) -> None:
    alloc = Allocator(standard)
    tau = [12.0, -7.5, 3.0, 0.25, 0.0, -1.5]
    want = alloc.allocate(tau).thrust_n.tolist()
    forms: list[object] = [tuple(tau), np.array(tau), np.array([tau]), np.array(tau, dtype=">f8"),
                           [np.float64(x) for x in tau], np.array(tau, dtype=np.float32)]
    for form in forms[:-1]:
        assert alloc.allocate(form).thrust_n.tolist() == want  # type: ignore[arg-type]
    np.testing.assert_allclose(alloc.allocate(forms[-1]).thrust_n, want, rtol=1e-6)  # type: ignore[arg-type]
    ints = alloc.allocate([10, 0, 0, 0, 0, 0])
    assert ints.tau_demanded.dtype == np.float64 and ints.tau_demanded[0] == 10.0
    flushed = alloc.allocate([1e-250, 5.0, 0.0, 0.0, 0.0, 0.0])
    assert flushed.tau_demanded[0] == 0.0 and flushed.thrust_n.tolist() == \
        alloc.allocate([0.0, 5.0, 0.0, 0.0, 0.0, 0.0]).thrust_n.tolist()
    with pytest.raises(AllocatorError):
        alloc.allocate(np.ones((2, 6)))
    with pytest.raises(AllocatorError):
        alloc.allocate([1.0, 2.0, 3.0, 4.0, 5.0, None])  # type: ignore[arg-type]


def test_allocation_is_frozen_and_its_arrays_read_only(standard: Vehicle) -> None:
    result = Allocator(standard).allocate([30.0, 5.0, 10.0, 0.5, 0.0, 2.0])
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.thrust_n = np.zeros(6)  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.scale = 0.5  # type: ignore[misc]
    for name in FIELDS:
        value = getattr(result, name)
        if isinstance(value, np.ndarray):
            assert not value.flags.writeable, name
            with pytest.raises(ValueError):
                value[0] = value[0]
    # Built once: the same object on every read.
    assert result.thrust_n is result.thrust_n and result.tau_achieved is result.tau_achieved


def test_lazy_fields_equal_their_definitions(standard: Vehicle) -> None:
    alloc = Allocator(standard, enabled=[True] * 5 + [False])
    for tau in random_wrenches(np.random.default_rng(42), 200):
        r = alloc.allocate(tau)
        np.testing.assert_array_equal(r.tau_achieved, standard.B @ r.thrust_n)
        np.testing.assert_array_equal(r.tau_unallocated, r.tau_demanded - r.tau_achieved)
        assert r.pwm_us.dtype == np.int64 and r.thrust_n.dtype == np.float64
        # 1100-1500-1900 µs: both sides span 400 µs.
        np.testing.assert_allclose(r.command_norm, (r.pwm_us - 1500) / 400.0, rtol=0, atol=1e-15)
        lo, hi = alloc.f_min_n, alloc.f_max_n
        np.testing.assert_array_equal(r.saturated_upper, (r.thrust_n >= hi * (1 - 1e-9)) & (hi > 0))
        np.testing.assert_array_equal(r.saturated_lower, (r.thrust_n <= lo * (1 - 1e-9)) & (lo < 0))
        assert r.scale == min(r.subsystem_scales)


def test_json_dict_is_plain_and_round_trips(standard: Vehicle) -> None:
    result = Allocator(standard).allocate([1000.0, 0, 0, 0, 0, 0])
    doc = result.to_json_dict()
    back = json.loads(json.dumps(doc))
    assert back == doc
    assert all(type(x) is float for x in doc["thrust_n"] + doc["tau_feasible"])
    assert all(type(p) is int for p in doc["pwm_us"])
    assert doc["saturated"]["upper"][2] is True and doc["scale"] == result.scale


def test_public_constructor_keeps_the_dataclass_fields(standard: Vehicle) -> None:
    r = Allocator(standard).allocate([20.0, 0, 5.0, 0, 0, 0])
    copy = Allocation(**{name: getattr(r, name) for name in FIELDS})
    assert copy.to_json_dict() == r.to_json_dict()
    assert "thrust_n=array(" in repr(copy)
    for clone in (pickle.loads(pickle.dumps(r)), copy_module.deepcopy(r)):
        assert clone.to_json_dict() == r.to_json_dict()
    assert Allocator(standard).neutral().pwm_us.tolist() == [1500] * 6


def test_pwm_table_agrees_with_the_curve_including_reversed_and_clamped(
        standard: Vehicle) -> None:
    curve = standard.curve_table.at_voltage(16.0)
    rng = np.random.default_rng(43)
    f = np.concatenate([rng.uniform(-45, 55, (3000, 3)),
                        np.array([[0.0, ZERO_THRUST_N, -ZERO_THRUST_N],
                                  [curve.fwd_f[0], -curve.rev_f[0], curve.fwd_f[-1]]])])
    for lo, hi in ((1100, 1900), (1200, 1750)):
        table = PwmTable(curve, [False, True, False], lo, 1500, hi)
        assert table.clamps == (lo != 1100)
        rows = np.array([table.pwm_list(row) for row in f.tolist()])
        signed = f * np.array([1.0, -1.0, 1.0])  # the reversed thruster mirrors its PWM
        want = np.where(np.abs(f) <= ZERO_THRUST_N, 1500,
                        np.rint(np.clip(curve.pwm_from_thrust(signed), lo, hi)))
        np.testing.assert_array_equal(rows, want)


def test_narrow_pwm_range_vehicle_clamps_and_stays_consistent(standard: Vehicle) -> None:
    narrow = dataclasses.replace(standard, pwm_min_us=1300, pwm_max_us=1700)
    alloc = Allocator(narrow)
    tau = random_wrenches(np.random.default_rng(44), 300)
    batch = alloc.allocate_batch(tau)
    for i, row in enumerate(tau):
        r = alloc.allocate(row)
        assert r.pwm_us.min() >= 1300 and r.pwm_us.max() <= 1700
        np.testing.assert_array_equal(batch.pwm_us[i], r.pwm_us)


@pytest.mark.parametrize("shape", ["tiny_null", "random_3x4", "random_2x3", "square_3x3",
                                   "one_dof"])
@pytest.mark.parametrize(("feasibility", "distribution"),
                         [(f, d) for f in Feasibility for d in Distribution])
def test_generated_kernel_equals_the_numpy_path(
        shape: str, feasibility: Feasibility, distribution: Distribution) -> None:
    rng = np.random.default_rng(45)
    t_mat = {
        # The null vector (1, -1, 0, 0)/sqrt(2) is 0 on thrusters 3 and 4: bounds without alpha.
        "tiny_null": np.array([[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]),
        "random_3x4": rng.normal(size=(3, 4)),
        "random_2x3": rng.normal(size=(2, 3)),
        "square_3x3": rng.normal(size=(3, 3)),
        "one_dof": np.array([[1.0, 0.5]]),
    }[shape]
    d, n = t_mat.shape
    lb, ub = -rng.uniform(20, 40, n), rng.uniform(30, 50, n)
    solver = SubsystemSolver(t_mat, lb, ub, feasibility, distribution)
    assert solver.plan is not None  # the generated kernel is under test
    demands = rng.normal(size=(400, d)) * 10.0 ** rng.uniform(-1, 2.5, size=(400, 1))
    demands[rng.random((400, d)) < 0.2] = 0.0
    for tau in demands.tolist():
        f, tau_f, _s1, ok, scale, back = solver.kernel(tau)
        g_f, g_tau_f, _g_s1, g_ok, g_scale, g_back = solver._solve_general(tau)
        np.testing.assert_allclose(f, g_f, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(tau_f, g_tau_f, rtol=1e-9, atol=1e-9)
        assert (ok, back) == (g_ok, g_back) and scale == pytest.approx(g_scale, rel=1e-9)
        assert np.all(np.array(f) <= ub) and np.all(np.array(f) >= lb)
