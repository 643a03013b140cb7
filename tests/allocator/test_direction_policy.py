"""Direction policy: one scale for the whole wrench, or one per subsystem, against the LP oracle;
the generated path against the plain orchestration (allocator.sequence)."""

from __future__ import annotations

import itertools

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
from allocator.subsystem import SubsystemSolver
from tests.allocator.oracle import linprog_scale, random_wrenches
from tests.support.vehicles import STANDARD_YAML

WHOLE = DirectionPolicy.WHOLE_WRENCH
PER = DirectionPolicy.PER_SUBSYSTEM
MODES = list(itertools.product(Feasibility, Distribution))
STANDARD = load_vehicle(STANDARD_YAML)


def _controlled(vehicle: Vehicle) -> list[int]:
    return sorted(i for sub in vehicle.subsystems for i in sub.dofs)


def _block_matrix(vehicle: Vehicle) -> np.ndarray:
    """B with every subsystem's rows restricted to its own thrusters (the coupling left out)."""
    m = np.zeros_like(vehicle.B)
    for sub in vehicle.subsystems:
        rows, cols = list(sub.dofs), list(sub.thrusters)
        m[np.ix_(rows, cols)] = vehicle.B[np.ix_(rows, cols)]
    return m


def test_the_default_is_the_whole_wrench(standard: Vehicle) -> None:
    assert Allocator(standard).direction_policy is WHOLE


@pytest.mark.parametrize("vehicle_name", ["standard", "heavy"])
def test_whole_wrench_scale_is_the_largest_common_scale_of_the_lp(
        vehicle_name: str, request: pytest.FixtureRequest) -> None:
    vehicle: Vehicle = request.getfixturevalue(vehicle_name)
    alloc = Allocator(vehicle, Feasibility.EXACT, Distribution.MIN_NORM, direction_policy=WHOLE)
    rows = _controlled(vehicle)
    blocks = _block_matrix(vehicle)[rows]
    for tau in random_wrenches(np.random.default_rng(2025), 400):
        if not np.any(tau[rows]):
            continue
        result = alloc.allocate(tau)
        expected = linprog_scale(blocks, tau[rows], alloc.f_min_n, alloc.f_max_n)
        assert result.scale == pytest.approx(expected, rel=1e-9, abs=1e-12)
        assert result.subsystem_scales == (result.scale,) * len(vehicle.subsystems)
        # Every subsystem gives that one scale of its demand: the 6-D direction is kept.
        np.testing.assert_allclose(blocks @ result.thrust_n, result.scale * tau[rows],
                                   rtol=1e-9, atol=1e-9 * np.abs(tau).max())
        assert not result.bounded_back


def test_whole_wrench_with_coupling_is_the_lp_of_the_coupled_vehicle(standard: Vehicle) -> None:
    # With the coupling cancelled the achieved wrench on every controlled DOF, the horizontals'
    # roll included, is one scale of the demand; the LP may use all six thrusters together.
    alloc = Allocator(standard, compensate_coupling=True, direction_policy=WHOLE)
    rows = _controlled(standard)
    b_c = standard.B[rows]
    for tau in random_wrenches(np.random.default_rng(2026), 400):
        if not np.any(tau[rows]):
            continue
        result = alloc.allocate(tau)
        expected = linprog_scale(b_c, tau[rows], alloc.f_min_n, alloc.f_max_n)
        assert result.scale == pytest.approx(expected, rel=1e-9, abs=1e-12)
        np.testing.assert_allclose(result.tau_achieved[rows], result.scale * tau[rows],
                                   rtol=1e-9, atol=1e-9 * np.abs(tau).max())


@pytest.mark.parametrize("coupling", [False, True])
def test_per_subsystem_scales_are_each_subsystems_lp(standard: Vehicle, coupling: bool) -> None:
    alloc = Allocator(standard, compensate_coupling=coupling, direction_policy=PER)
    h, v = standard.subsystems
    t_h, t_v = standard.subsystem_matrix(0), standard.subsystem_matrix(1)
    lo, hi = alloc.f_min_n, alloc.f_max_n
    for tau in random_wrenches(np.random.default_rng(2027), 300):
        result = alloc.allocate(tau)
        f_h = result.thrust_n[list(h.thrusters)]
        tau_h, tau_v = tau[list(h.dofs)], tau[list(v.dofs)]
        if np.any(tau_h):
            want = linprog_scale(t_h, tau_h, lo[list(h.thrusters)], hi[list(h.thrusters)])
            assert result.subsystem_scales[0] == pytest.approx(want, rel=1e-9, abs=1e-12)
        # The verticals scale the pilot's (Z, K) on top of cancelling the horizontals' coupling.
        fixed = -standard.B[np.ix_(list(v.dofs), list(h.thrusters))] @ f_h if coupling \
            else np.zeros(2)
        if np.any(tau_v):
            want = linprog_scale(t_v, tau_v, lo[list(v.thrusters)], hi[list(v.thrusters)], fixed)
            assert result.subsystem_scales[1] == pytest.approx(want, rel=1e-9, abs=1e-12)


def test_the_issue_example_bends_per_subsystem_and_not_whole(standard: Vehicle) -> None:
    # Full surge and sway (sticks x = y = 1000): the horizontals can give 0.646 of it, the
    # verticals all of their (zero) demand plus the roll cancellation.
    tau = [100.0, 100.0, 0.0, 0.0, 0.0, 0.0]
    per = Allocator(standard, compensate_coupling=True, direction_policy=PER).allocate(tau)
    whole = Allocator(standard, compensate_coupling=True, direction_policy=WHOLE).allocate(tau)
    assert per.subsystem_scales == pytest.approx((0.6456, 1.0), abs=1e-4)
    assert whole.subsystem_scales == pytest.approx((0.6456, 0.6456), abs=1e-4)
    assert whole.scale == per.scale


CONFIGS = [
    {"feasibility": f, "distribution": d, "compensate_coupling": c, "direction_policy": p}
    for (f, d), c, p in itertools.product(MODES, (False, True), DirectionPolicy)
] + [
    {"enabled": [True, False, True, True, True, True], "compensate_coupling": True},
    {"enabled": [True] * 5 + [False], "compensate_coupling": True},
    {"enabled": [True] * 5 + [False], "compensate_coupling": True, "direction_policy": PER},
    {"weights": [1, 2, 3, 4, 5, 6], "compensate_coupling": True},
    {"weights": [1, 2, 3, 4, 5, 6], "compensate_coupling": True, "direction_policy": PER},
]


@pytest.mark.parametrize("options", CONFIGS)
def test_generated_path_equals_the_plain_orchestration_bit_for_bit(options: dict[str, object]
                                                                   ) -> None:
    alloc = Allocator(STANDARD, **options)  # type: ignore[arg-type]
    edge = np.vstack([np.zeros((1, 6)), np.eye(6) * 1e300, np.eye(6) * 400.0,
                      [[0.0, 100.0, -80.0, 0.0, 0.0, 0.0], [100.0, 100.0, 0.0, 0.0, 0.0, 0.0]]])
    for tau in np.vstack([random_wrenches(np.random.default_rng(46), 300), edge]):
        assert alloc.allocate(tau).to_json_dict() == alloc.allocate_reference(tau).to_json_dict()


moderate = st.floats(min_value=-300.0, max_value=300.0)
wrench = st.lists(st.one_of(moderate, st.just(0.0)), min_size=6, max_size=6)
COUPLED_WHOLE = [Allocator(STANDARD, f, d, compensate_coupling=True, direction_policy=WHOLE)
                 for f, d in MODES if f is not Feasibility.NONE]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tau=wrench)
def test_whole_wrench_keeps_the_six_dof_direction(tau: list[float]) -> None:
    rows = _controlled(STANDARD)
    demand = np.array(tau)[rows]
    for alloc in COUPLED_WHOLE:
        result = alloc.allocate(tau)
        assert np.all(result.thrust_n <= alloc.f_max_n)
        assert np.all(result.thrust_n >= alloc.f_min_n)
        np.testing.assert_allclose(result.tau_achieved[rows], result.scale * demand, rtol=1e-9,
                                   atol=1e-9 * max(1.0, float(np.abs(demand).max())))


@pytest.mark.parametrize("variant", ["fixed_inside", "fixed_anywhere", "cap"])
@pytest.mark.parametrize("shape", ["random_3x4", "random_2x3", "bluerov_vertical"])
@pytest.mark.parametrize(("feasibility", "distribution"), MODES)
def test_kernel_variants_equal_the_numpy_path(
        variant: str, shape: str, feasibility: Feasibility, distribution: Distribution) -> None:
    rng = np.random.default_rng(47)
    t_mat = {"random_3x4": rng.normal(size=(3, 4)), "random_2x3": rng.normal(size=(2, 3)),
             "bluerov_vertical": STANDARD.subsystem_matrix(1)}[shape]
    d, n = t_mat.shape
    lb, ub = -rng.uniform(20, 40, n), rng.uniform(30, 50, n)
    solver = SubsystemSolver(t_mat, lb, ub, feasibility, distribution)
    assert solver.plan is not None
    rows = 300
    demands = rng.normal(size=(rows, d)) * 10.0 ** rng.uniform(-1, 2.5, size=(rows, 1))
    demands[rng.random((rows, d)) < 0.2] = 0.0
    demands[:10] = 0.0  # the fixed part alone
    fixed = cap = None
    if variant == "cap":
        cap = rng.uniform(0.0, 1.0, rows)
        cap[rng.random(rows) < 0.2] = 1.0
    else:
        # A fixed part from thrusts inside the box (attainable), or anywhere up to twice it.
        box = rng.uniform(lb, ub, size=(rows, n)) * (1.0 if variant == "fixed_inside" else 2.0)
        fixed = box @ t_mat.T
    for i in range(rows):
        e = None if fixed is None else fixed[i].tolist()
        c = None if cap is None else float(cap[i])
        ans = solver.solve(demands[i].tolist(), e, c)
        ref = solver._solve_general(demands[i].tolist(), e, c)
        np.testing.assert_allclose(ans.thrust_n, ref[0], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(ans.tau_feasible, ref[1], rtol=1e-9, atol=1e-9)
        assert (ans.accepted, ans.bounded_back) == (ref[3], ref[5]), i
        assert ans.scale == pytest.approx(ref[4], rel=1e-9, abs=1e-12)
        assert ans.stage1_scale == pytest.approx(ref[2], rel=1e-9, abs=1e-12)
        f = np.array(ans.thrust_n)
        assert np.all(f <= ub) and np.all(f >= lb)
        if cap is not None:
            assert ans.scale <= cap[i] or not np.any(demands[i])
        if fixed is not None and variant == "fixed_inside" and feasibility is Feasibility.EXACT \
                and distribution is Distribution.MIN_NORM:
            # What the thrusters make is the fixed part plus the scale times the demand (the
            # pseudo-inverse of an attainable fixed part may still leave the box).
            np.testing.assert_allclose(t_mat @ f, fixed[i] + ans.scale * demands[i],
                                       rtol=1e-9, atol=1e-9 * max(1.0, np.abs(fixed[i]).max(),
                                                                  np.abs(demands[i]).max()))
