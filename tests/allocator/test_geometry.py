"""Effectiveness matrices of the shipped vehicles against literal expected matrices."""

from __future__ import annotations

import numpy as np
import pytest

from allocator import DOF_NAMES, Thruster, Vehicle
from allocator.effectiveness import effectiveness_matrix

S = 0.70710678  # 1/sqrt(2), as written in the YAML

# Rows X Y Z K M N; by hand from geometry B (bluerov2-t200.md §2.2) about the centre of mass,
# in FRD, columns [d; r × d].
STANDARD_B = np.array([
    [-S, -S, S, S, 0, 0],
    [S, -S, S, -S, 0, 0],
    [0, 0, 0, 0, 1, 1],
    [-0.011 * S, 0.011 * S, -0.011 * S, 0.011 * S, 0.109, -0.109],
    [-0.011 * S, -0.011 * S, 0.011 * S, 0.011 * S, 0, 0],
    [0.232 * S, -0.232 * S, -0.242 * S, 0.242 * S, 0, 0],
])

# Heavy: von Benzon positions, ArduSub VECTORED_6DOF signs (bluerov2-t200.md §2.3 derived check).
HEAVY_B = np.array([
    [-S, -S, S, S, 0, 0, 0, 0],
    [S, -S, S, -S, 0, 0, 0, 0],
    [0, 0, 0, 0, 1, 1, 1, 1],
    [-0.085 * S, 0.085 * S, -0.085 * S, 0.085 * S, 0.218, -0.218, 0.218, -0.218],
    [-0.085 * S, -0.085 * S, 0.085 * S, 0.085 * S, -0.120, -0.120, 0.120, 0.120],
    [0.267 * S, -0.267 * S, -0.267 * S, 0.267 * S, 0, 0, 0, 0],
])


def test_standard_matrix_matches_literal(standard: Vehicle) -> None:
    np.testing.assert_allclose(standard.B, STANDARD_B, atol=1e-9)
    # The reference's derived yaw arms for geometry B: 0.164 (front) and 0.171 (rear).
    assert standard.B[5, 0] == pytest.approx(0.164, abs=5e-4)
    assert standard.B[5, 2] == pytest.approx(-0.171, abs=5e-4)
    assert standard.B[3, 4] == pytest.approx(0.109, abs=1e-12)


def test_heavy_matrix_matches_literal(heavy: Vehicle) -> None:
    np.testing.assert_allclose(heavy.B, HEAVY_B, atol=1e-9)
    assert heavy.B[5, 0] == pytest.approx(0.1888, abs=1e-4)  # Wu 2018 yaw arm
    assert heavy.B[3, 0] == pytest.approx(-0.0601, abs=1e-4)


def test_matrix_is_read_only(standard: Vehicle) -> None:
    with pytest.raises(ValueError):
        standard.B[0, 0] = 1.0


def test_columns_are_force_and_moment() -> None:
    b = effectiveness_matrix([[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    # A thruster 1 m ahead pushing to starboard: Y force and a positive (nose-to-starboard) yaw.
    np.testing.assert_array_equal(b[:, 0], [0, 1, 0, 0, 0, 1])


def test_subsystems_of_standard_frame(standard: Vehicle) -> None:
    horizontal, vertical = standard.subsystems
    assert horizontal.dof_names == ("X", "Y", "N")
    assert vertical.dof_names == ("Z", "K")
    assert horizontal.thrusters == (0, 1, 2, 3)
    assert vertical.thrusters == (4, 5)
    assert [t.channel for t in standard.thrusters] == [1, 2, 3, 4, 5, 6]
    assert len(DOF_NAMES) == 6


def test_thruster_vectors_are_frozen() -> None:
    t = Thruster("a", np.zeros(3), np.array([1.0, 0, 0]), 10.0, -5.0, 1)
    with pytest.raises(ValueError):
        t.r_b_m[0] = 3.0
    assert isinstance(t, Thruster)
    assert Vehicle.__dataclass_params__.frozen  # type: ignore[attr-defined]
