"""ArduPilot SITL's submarine as a plant (config/sim_sitl_vectored.yaml): the figures of
the reference notes (ardusub-control-and-sitl-physics.md §4) come out of the simulator."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from allocator.vehicle_config import KGF_N
from simulator import Simulation
from simulator.config import SimConfig, load_sim_config
from simulator.dynamics import SixDofModel
from tests.simulator.sim_helpers import REPO

SITL_FILE = REPO / "config" / "sim_sitl_vectored.yaml"
F_MAX_N = 51.48
ARM_M = 0.25
MASS_KG = 10.5
INERTIA_KG_M2 = 0.268

# ArduSub's VECTORED motor factors (AP_Motors6DOF.cpp): roll, pitch, yaw, throttle, forward,
# lateral per motor
FACTORS = np.array([
    [0, 0, 1, 0, -1, 1],
    [0, 0, -1, 0, -1, -1],
    [0, 0, -1, 0, 1, 1],
    [0, 0, 1, 0, 1, -1],
    [1, 0, 0, -1, 0, 0],
    [-1, 0, 0, -1, 0, 0],
], dtype=float)


@pytest.fixture(scope="module")
def sitl() -> SimConfig:
    return load_sim_config(SITL_FILE)


def _sitl_thrust_n(pwm_us: float) -> float:
    if 1475 <= pwm_us <= 1525:
        return 0.0
    u = (pwm_us - 1500.0) / 400.0
    return F_MAX_N * u * abs(u)


def test_every_row_of_the_table_is_the_formula() -> None:
    with (REPO / "config" / "sitl-submarine-thrust.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert {float(r["voltage_V"]) for r in rows} == {10.0, 12.0, 14.0, 16.0, 18.0, 20.0}
    for row in rows:
        expected = _sitl_thrust_n(float(row["pwm_us"]))
        assert float(row["force_kgf"]) * KGF_N == pytest.approx(expected, abs=1e-5), row


def test_thrust_is_quadratic_with_a_dead_zone(sitl: SimConfig) -> None:
    sim = Simulation(sitl)
    for pwm in (1100.0, 1300.0, 1474.0, 1475.0, 1500.0, 1525.0, 1526.0, 1613.0, 1900.0):
        thrust = sim.thrusters.steady_thrust_n(np.full(6, pwm))
        scale = np.array(sitl.thrust_scales)
        np.testing.assert_allclose(thrust / scale, _sitl_thrust_n(pwm), atol=2e-3)


def test_the_wrench_per_thruster_is_sitls_factors(sitl: SimConfig) -> None:
    # SITL: force = (forward, lateral, -throttle) * F, moment = (roll, pitch, yaw) * F * 0.25 m
    expected = np.column_stack([FACTORS[:, 4], FACTORS[:, 5], -FACTORS[:, 3],
                                ARM_M * FACTORS[:, 0], ARM_M * FACTORS[:, 1],
                                ARM_M * FACTORS[:, 2]]).T
    effective = np.asarray(sitl.vehicle.B) * np.array(sitl.thrust_scales)
    np.testing.assert_allclose(effective, expected, atol=1e-8)
    assert [t.channel for t in sitl.vehicle.thrusters] == [1, 2, 3, 4, 5, 6]


def test_body_accelerations_are_sitls(sitl: SimConfig) -> None:
    body = sitl.body
    assert body.mass_kg == MASS_KG and not any(body.added_mass)
    assert body.inertia_cg_kg_m2 == (INERTIA_KG_M2,) * 3
    assert body.buoyancy_n - body.weight_n == pytest.approx(MASS_KG / 16.76, abs=0.01)
    assert sitl.thrusters.time_constant_s == 0.0
    model = SixDofModel(body)
    still = np.zeros(6)
    level = np.array([0.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    effective = np.asarray(sitl.vehicle.B) * np.array(sitl.thrust_scales)
    rest = model.nu_dot(level, still, np.zeros(6))
    # the notes' derived peaks, every thruster at full command in the DOF's direction:
    # surge 19.6, heave 9.8 m/s², roll 96, yaw 192 rad/s²
    for dof, signs, peak in [(0, (-1, -1, 1, 1, 0, 0), 19.6), (2, (0, 0, 0, 0, 1, 1), 9.8),
                             (3, (0, 0, 0, 0, 1, -1), 96.0), (5, (1, -1, -1, 1, 0, 0), 192.0)]:
        tau = effective @ (F_MAX_N * np.array(signs, dtype=float))
        accel = model.nu_dot(level, still, tau) - rest
        assert accel[dof] == pytest.approx(peak, rel=0.01), dof
        assert np.count_nonzero(np.abs(accel) > 1e-9) == 1, dof
    # righting about 6 sin(tilt) N·m in roll and pitch; quadratic drag only
    for axis in (3, 4):
        tilted = level.copy()
        tilted[axis] = 0.3
        # g(eta) is on the left of M nu_dot + ... + g = tau: positive is righting
        assert model.restoring(tilted)[axis] == pytest.approx(6.0 * math.sin(0.3), rel=0.01)
    drag = model.damping(np.ones(6)) @ np.ones(6)
    np.testing.assert_allclose(drag, [48.3, 62.1, 69.0, 7.08, 7.08, 7.08])
