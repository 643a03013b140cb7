"""allocator.envelope: the attainable-set numbers and polygons, against hand-checkable cases."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from allocator import Allocator, load_vehicle
from allocator.envelope import hull_2d, summarize, zonogon, zonotope_faces

CONFIG = Path(__file__).resolve().parents[2] / "config"


def test_hull_of_a_square_with_inner_points_is_its_corners_counter_clockwise() -> None:
    pts = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.2, 0.7], [1, 0.5]], float)
    hull = hull_2d(pts)
    assert hull.tolist() == [[0, 0], [1, 0], [1, 1], [0, 1]]
    x, y = hull[:, 0], hull[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(1.0)


def test_zonogon_of_two_orthogonal_thrusters_is_the_box_of_their_bounds() -> None:
    hull = zonogon(np.eye(2), np.array([-1.0, -2.0]), np.array([3.0, 4.0]))
    assert sorted(map(tuple, hull.tolist())) == [(-1, -2), (-1, 4), (3, -2), (3, 4)]


def test_zonotope_faces_of_a_cube_are_its_six_squares() -> None:
    faces = zonotope_faces(np.eye(3), -np.ones(3), np.ones(3))
    assert len(faces) == 6
    for face in faces:
        assert face.shape == (4, 3)
        # each face lies in one plane |coordinate| = 1
        assert any(np.allclose(np.abs(face[:, i]), 1.0) for i in range(3))


def test_summary_of_the_standard_vehicle() -> None:
    vehicle = load_vehicle(CONFIG / "bluerov2.yaml")
    alloc = Allocator(vehicle)
    k = [s.name for s in vehicle.subsystems].index("vertical")
    env = summarize(vehicle, alloc.f_min_n, alloc.f_max_n, k)
    members = list(vehicle.subsystems[k].thrusters)
    z = vehicle.subsystems[k].dof_names.index("Z")
    # two vertical thrusters pushing along Z: the extremes are their summed bounds
    t_z = vehicle.subsystem_matrix(k)[z]
    lo, hi = alloc.f_min_n[members], alloc.f_max_n[members]
    want_max = float(np.sum(np.where(t_z > 0, hi, lo) * t_z))
    assert env.max["Z"] == pytest.approx(want_max, rel=1e-9)
    assert env.min["Z"] < 0 < env.max["Z"]
    # the fraction against an independent area: scipy's hull of every corner of the thrust box
    # (2^n combinations of the bounds) mapped through T, beside Garus' diamond 2·tau_Z·tau_K
    corners = np.array(list(itertools.product(*zip(lo, hi, strict=True))))
    attainable = ConvexHull(corners @ vehicle.subsystem_matrix(k).T).volume
    diamond = 2.0 * math.prod(env.garus_tau_max.values())
    assert len(env.garus_tau_max) == 2
    assert env.octahedron_fraction == pytest.approx(diamond / attainable, rel=1e-9)
    assert 0.0 < env.octahedron_fraction <= 1.0  # NaN fails here: the subsystem is not flat
    assert env.condition >= 1.0
    assert env.garus_tau_max["Z"] <= min(env.max["Z"], -env.min["Z"]) + 1e-9
