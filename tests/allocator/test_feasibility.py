"""Stage 1: Garus' equations on hand-computed cases, and the exact attainable set."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from allocator import Allocator, Feasibility, Vehicle
from allocator.feasibility import (
    ZonotopeFacets,
    garus_eq8,
    garus_feasible,
    garus_sum,
    garus_tau_max,
    octahedron_volume,
    symmetric_limits,
    zonotope_volume,
)

S = np.sqrt(0.5)
# A symmetric BlueROV2-like horizontal layout (allocation-methods.md §1): thrusters at
# (±0.156, ±0.111) m, axes at 45°, so every |T_ij| in the X and Y rows is s and the N arm is a.
A = (0.156 + 0.111) * S
T_SYM = np.array([[-S, -S, S, S], [S, -S, S, -S], [A, -A, -A, A]])


def test_tau_max_by_hand() -> None:
    tau_max = garus_tau_max(T_SYM, np.ones(4))
    np.testing.assert_allclose(tau_max, [4 * S, 4 * S, 4 * A])
    # With per-thruster limits 1, 2, 3, 4: X max = s(1+2+3+4).
    np.testing.assert_allclose(garus_tau_max(T_SYM, [1, 2, 3, 4])[0], 10 * S)


def test_symmetric_limits_take_the_weaker_side() -> None:
    np.testing.assert_array_equal(symmetric_limits([-39.9, -60.0], [51.4, 50.0]), [39.9, 50.0])


def test_inside_is_accepted_unchanged() -> None:
    tau_max = np.array([4.0, 2.0, 1.0])
    tau = np.array([1.0, 0.5, 0.25])  # 1/4 + 1/4 + 1/4 = 0.75 <= 1 (eq. 6)
    assert garus_sum(tau, tau_max) == pytest.approx(0.75)
    out, scale, accepted = garus_feasible(tau, tau_max)
    assert accepted and scale == 1.0
    np.testing.assert_array_equal(out, tau)


def test_on_the_face_is_accepted() -> None:
    out, scale, accepted = garus_feasible([2.0, -1.0, 0.0], [4.0, 2.0, 1.0])
    assert accepted and scale == 1.0 and out.tolist() == [2.0, -1.0, 0.0]


def test_outside_is_scaled_onto_the_face_as_eq8() -> None:
    tau_max = np.array([4.0, 2.0, 1.0])
    tau = np.array([4.0, -2.0, 1.0])  # sum 3
    out, scale, accepted = garus_feasible(tau, tau_max)
    assert not accepted and scale == pytest.approx(1 / 3)
    np.testing.assert_allclose(out, [4 / 3, -2 / 3, 1 / 3])
    # By hand, eq. (8): tau'_1 = (1/4 + |(-2)/4|/2 + |1/4|/1)^-1 = (1/4+1/4+1/4)^-1 = 4/3.
    np.testing.assert_allclose(garus_eq8(tau, tau_max), out, rtol=1e-15)
    assert garus_sum(out, tau_max) == pytest.approx(1.0)


def test_eq8_agrees_with_the_nonsingular_form_everywhere_x_is_nonzero() -> None:
    rng = np.random.default_rng(7)
    tau_max = np.array([3.0, 5.0, 0.7])
    for _ in range(200):
        tau = rng.normal(size=3) * 10
        out, _, accepted = garus_feasible(tau, tau_max)
        if not accepted:
            np.testing.assert_allclose(garus_eq8(tau, tau_max), out, rtol=1e-12)


def test_x_zero_is_an_ordinary_input() -> None:
    tau_max = np.array([4.0, 2.0, 1.0])
    out, scale, accepted = garus_feasible([0.0, 3.0, 1.0], tau_max)  # eq. (8) would divide by 0
    # sum = 3/2 + 1 = 2.5 -> scale 0.4
    assert not accepted and scale == pytest.approx(0.4)
    np.testing.assert_allclose(out, [0.0, 1.2, 0.4])
    with pytest.raises(ZeroDivisionError):
        garus_eq8([0.0, 3.0, 1.0], tau_max)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_single_axis_demand_scales_to_tau_max(axis: int) -> None:
    tau_max = np.array([4.0, 2.0, 1.0])
    tau = np.zeros(3)
    tau[axis] = -10.0
    out, scale, accepted = garus_feasible(tau, tau_max)
    assert not accepted and scale == pytest.approx(tau_max[axis] / 10.0)
    assert out[axis] == pytest.approx(-tau_max[axis]) and np.count_nonzero(out) == 1


def test_zero_demand_and_missing_axis() -> None:
    assert garus_feasible([0, 0, 0], [1, 1, 1])[1:] == (1.0, True)
    out, scale, accepted = garus_feasible([1.0, 0.0], [0.0, 1.0])  # no thruster reaches axis 0
    assert scale == 0.0 and not accepted and out.tolist() == [0.0, 0.0]


def test_octahedron_is_two_thirds_of_the_symmetric_attainable_set() -> None:
    lb, ub = -np.ones(4), np.ones(4)
    frac = octahedron_volume(garus_tau_max(T_SYM, np.ones(4))) / zonotope_volume(T_SYM, lb, ub)
    assert frac == pytest.approx(2 / 3, rel=1e-12)  # allocation-methods.md §1


def test_paper_iff_is_false_attainable_point_outside_octahedron() -> None:
    # allocation-methods.md §1: f = (1, -1, 1, 1) is attainable with Garus sum 1.5.
    facets = ZonotopeFacets.build(T_SYM, -np.ones(4), np.ones(4))
    tau = T_SYM @ np.array([1.0, -1.0, 1.0, 1.0])
    assert garus_sum(tau, garus_tau_max(T_SYM, np.ones(4))) == pytest.approx(1.5)
    assert facets.scale(tau) == pytest.approx(1.0)
    assert facets.limit_batch(tau[None, :])[0] == pytest.approx(1.0, rel=1e-12)  # on the boundary


def test_facets_support_every_vertex_of_the_zonotope() -> None:
    rng = np.random.default_rng(3)
    t = rng.normal(size=(3, 5))
    lb, ub = -rng.uniform(0.5, 2, 5), rng.uniform(0.5, 2, 5)
    facets = ZonotopeFacets.build(t, lb, ub)
    assert facets.normals.shape[0] == 2 * 10  # 2 · C(5, 2) distinct normals
    for corner in itertools.product(*zip(lb, ub, strict=True)):
        v = t @ np.array(corner)
        assert np.all(facets.normals @ v <= facets.offsets + 1e-12)


def test_garus_with_asymmetric_bounds_uses_the_weaker_side(standard: Vehicle) -> None:
    alloc = Allocator(standard, Feasibility.GARUS)
    horizontal = alloc.subsystem_solvers[0]
    # X row |T| = s each; f_sym = 39.9 (reverse), not 51.4.
    assert horizontal.tau_max[0] == pytest.approx(4 * S * 39.9, rel=1e-8)
    # A pure surge demand at Garus' limit is feasible and needs no reverse thrust beyond 39.9 N.
    result = alloc.allocate([4 * S * 39.9, 0, 0, 0, 0, 0])
    assert result.feasible and np.all(result.thrust_n >= -39.9 - 1e-9)
    assert not alloc.allocate([4 * S * 39.9 * 1.01, 0, 0, 0, 0, 0]).feasible
