"""The Fossen 6-DOF model: equilibria, terminal speeds, signs, restoring, energy, convergence,
and the float path the simulation steps with against the matrix form."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from simulator.dynamics import (
    BodyParameters,
    SixDofModel,
    euler_from_quaternion,
    quaternion_from_euler,
    rotation_matrix,
    rotation_matrix_q,
)

DT_S = 0.005


def run(
    model: SixDofModel,
    tau: list[float],
    duration_s: float,
    eta0: list[float] | None = None,
    nu0: list[float] | None = None,
    dt_s: float = DT_S,
) -> tuple[np.ndarray, np.ndarray]:
    eta = np.array(eta0 if eta0 is not None else [0.0] * 6)
    nu = np.array(nu0 if nu0 is not None else [0.0] * 6)
    tau_arr = np.array(tau, dtype=np.float64)
    for _ in range(round(duration_s / dt_s)):
        eta, nu = model.step_rk4(eta, nu, tau_arr, dt_s)
    return eta, nu


def test_zero_thrust_neutral_buoyancy_stays_at_rest(body: BodyParameters) -> None:
    eta, nu = run(SixDofModel(body), [0.0] * 6, 5.0, eta0=[1.0, 2.0, 3.0, 0.0, 0.0, 0.5])
    np.testing.assert_allclose(eta, [1.0, 2.0, 3.0, 0.0, 0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(nu, 0.0, atol=1e-12)


def test_mass_matrix_is_symmetric_positive_definite(body_offset_cg: BodyParameters) -> None:
    model = SixDofModel(body_offset_cg)
    np.testing.assert_allclose(model.m, model.m.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(model.m) > 0.0)
    # off-centre CG couples surge with pitch: M[0, 4] = m z_g
    assert model.m[0, 4] == pytest.approx(13.5 * 0.02)


def test_coriolis_is_skew_symmetric(body_offset_cg: BodyParameters) -> None:
    model = SixDofModel(body_offset_cg)
    nu = np.array([0.3, -0.2, 0.1, 0.4, -0.5, 0.6])
    c = model.coriolis(nu)
    np.testing.assert_allclose(c, -c.T, atol=1e-12)
    assert float(nu @ c @ nu) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("x_n", [10.0, 40.0, -25.0])
def test_constant_surge_force_reaches_terminal_speed(body: BodyParameters, x_n: float) -> None:
    d_lin, d_quad = body.damping_linear[0], body.damping_quadratic[0]
    # X = d_lin u + d_quad u |u|, solved for u
    u_expected = math.copysign(
        (-d_lin + math.sqrt(d_lin**2 + 4.0 * d_quad * abs(x_n))) / (2.0 * d_quad), x_n
    )
    eta, nu = run(SixDofModel(body), [x_n, 0, 0, 0, 0, 0], 10.0)
    assert nu[0] == pytest.approx(u_expected, rel=0.01)
    assert abs(nu[1]) < 1e-9 and abs(nu[5]) < 1e-9
    assert math.copysign(1.0, eta[0]) == math.copysign(1.0, x_n)


def test_heave_force_moves_down_at_terminal_speed(body: BodyParameters) -> None:
    z_n = 30.0
    d_lin, d_quad = body.damping_linear[2], body.damping_quadratic[2]
    w_expected = (-d_lin + math.sqrt(d_lin**2 + 4.0 * d_quad * z_n)) / (2.0 * d_quad)
    eta, nu = run(SixDofModel(body), [0, 0, z_n, 0, 0, 0], 8.0)
    assert nu[2] == pytest.approx(w_expected, rel=0.01)
    assert eta[2] > 0.5 * w_expected * 8.0  # positive Z pushes down: depth grows


def test_positive_yaw_torque_turns_nose_to_starboard(body: BodyParameters) -> None:
    eta, nu = run(SixDofModel(body), [0, 0, 0, 0, 0, 1.0], 2.0)
    assert nu[5] > 0.1
    assert eta[5] > 0.1
    d_lin, d_quad = body.damping_linear[5], body.damping_quadratic[5]
    r_expected = (-d_lin + math.sqrt(d_lin**2 + 4.0 * d_quad * 1.0)) / (2.0 * d_quad)
    _, nu_long = run(SixDofModel(body), [0, 0, 0, 0, 0, 1.0], 10.0)
    assert nu_long[5] == pytest.approx(r_expected, rel=0.01)


def test_heading_moves_surge_along_ned(body: BodyParameters) -> None:
    eta, _ = run(SixDofModel(body), [20.0, 0, 0, 0, 0, 0], 3.0, eta0=[0, 0, 0, 0, 0, math.pi / 2])
    assert eta[1] > 0.5  # heading east: forward motion increases y (east)
    assert abs(eta[0]) < 1e-6


def test_rolled_vehicle_with_cb_above_cg_rights_itself(body: BodyParameters) -> None:
    model = SixDofModel(body)
    g = model.restoring(np.array([0, 0, 0, 0.3, 0, 0]))
    assert g[3] > 0.0  # g is on the left-hand side: positive g_K means a negative (righting) moment
    eta, _ = run(model, [0.0] * 6, 60.0, eta0=[0, 0, 0, 0.3, -0.2, 0])
    assert abs(eta[3]) < 0.3 * 0.2
    assert abs(eta[4]) < 0.2 * 0.2


def test_heavy_vehicle_sinks(body: BodyParameters) -> None:
    heavy = dataclasses.replace(body, volume_m3=0.0134)
    assert heavy.weight_n > heavy.buoyancy_n
    eta, nu = run(SixDofModel(heavy), [0.0] * 6, 5.0)
    assert nu[2] > 0.0 and eta[2] > 0.0


def test_energy_of_unforced_damped_system_decreases(body_offset_cg: BodyParameters) -> None:
    model = SixDofModel(body_offset_cg)
    eta = np.array([0.0, 0.0, 2.0, 0.4, -0.3, 1.0])
    nu = np.array([0.5, -0.3, 0.2, 0.8, -0.6, 0.9])
    tau = np.zeros(6)
    energy = [model.kinetic_energy_j(nu) + model.potential_energy_j(eta)]
    for _ in range(2000):
        eta, nu = model.step_rk4(eta, nu, tau, DT_S)
        energy.append(model.kinetic_energy_j(nu) + model.potential_energy_j(eta))
    steps = np.diff(energy)
    assert np.all(steps <= 1e-9)
    assert energy[-1] < 0.5 * energy[0] + 0.5 * min(energy)


def test_restoring_matches_fossen_closed_form(body_offset_cg: BodyParameters) -> None:
    p = dataclasses.replace(body_offset_cg, volume_m3=0.0140)
    model = SixDofModel(p)
    phi, theta = 0.3, -0.2
    w, b = p.weight_n, p.buoyancy_n
    xg, yg, zg = p.r_g_b_m
    xb, yb, zb = p.r_b_b_m
    sphi, cphi, sth, cth = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    # Fossen 2011, ch. 4.1 (restoring forces of a submerged vehicle), written out
    expected = [
        (w - b) * sth,
        -(w - b) * cth * sphi,
        -(w - b) * cth * cphi,
        -(yg * w - yb * b) * cth * cphi + (zg * w - zb * b) * cth * sphi,
        (zg * w - zb * b) * sth + (xg * w - xb * b) * cth * cphi,
        -(xg * w - xb * b) * cth * sphi - (yg * w - yb * b) * sth,
    ]
    np.testing.assert_allclose(model.restoring(np.array([0, 0, 0, phi, theta, 0.7])), expected)


def test_rotation_matrix_is_orthonormal() -> None:
    r = rotation_matrix(0.3, -0.4, 2.0)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)


def test_rk4_agrees_with_smaller_step(body_offset_cg: BodyParameters) -> None:
    model = SixDofModel(body_offset_cg)
    tau = [30.0, -10.0, 15.0, 0.5, -0.3, 1.2]
    eta_a, nu_a = run(model, tau, 3.0, dt_s=0.005)
    eta_b, nu_b = run(model, tau, 3.0, dt_s=0.0025)
    np.testing.assert_allclose(eta_a, eta_b, atol=1e-6)
    np.testing.assert_allclose(nu_a, nu_b, atol=1e-6)
    assert np.linalg.norm(nu_a) > 0.1  # the run actually moved


def test_quaternion_euler_round_trip() -> None:
    for angles in ([0.3, -0.4, 2.0], [-3.0, 1.2, -0.1], [0.0, 0.0, math.pi - 1e-3]):
        q = quaternion_from_euler(*angles)
        assert float(np.linalg.norm(q)) == pytest.approx(1.0)
        np.testing.assert_allclose(euler_from_quaternion(q), angles, atol=1e-12)
        np.testing.assert_allclose(rotation_matrix_q(q), rotation_matrix(*angles), atol=1e-12)


def test_tumbling_through_ninety_degrees_pitch_stays_finite(body: BodyParameters) -> None:
    model = SixDofModel(body)
    x = model.state_from(np.zeros(6), np.zeros(6))
    pitches = []
    for _ in range(1000):  # 5 s of a pitch torque far beyond the righting moment
        x = model.step_state_rk4(x, np.array([0, 0, 0, 0, 3.0, 0]), DT_S)
        pitches.append(model.eta_nu_of(x)[0][4])
    assert np.all(np.isfinite(x))
    assert float(np.linalg.norm(x[3:7])) == pytest.approx(1.0)
    assert max(pitches) > math.radians(89.0)  # it went over the top


def _matrix_form_rk4(model: SixDofModel, x: np.ndarray, tau: np.ndarray,
                     dt_s: float) -> np.ndarray:
    """Classic RK4 on the matrix-form derivative, quaternion renormalised, in numpy."""
    k1 = model.state_derivative(x, tau)
    k2 = model.state_derivative(x + 0.5 * dt_s * k1, tau)
    k3 = model.state_derivative(x + 0.5 * dt_s * k2, tau)
    k4 = model.state_derivative(x + dt_s * k3, tau)
    out = x + dt_s / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    out[3:7] /= np.linalg.norm(out[3:7])
    return out


def _unbalanced(body: BodyParameters) -> BodyParameters:
    """Off-centre CG and CB, buoyant: every term of M, C, D and g is non-zero somewhere."""
    return dataclasses.replace(body, volume_m3=0.0139, r_b_b_m=(0.004, 0.003, -0.03))


def test_float_derivative_is_the_matrix_form(body_offset_cg: BodyParameters) -> None:
    model = SixDofModel(_unbalanced(body_offset_cg))
    rng = np.random.default_rng(7)
    for _ in range(50):
        # the RK4 stages evaluate the derivative off the unit sphere too
        x = np.concatenate((rng.normal(size=3), rng.normal(size=4) * 0.6, rng.normal(size=6)))
        tau = rng.normal(scale=20.0, size=6)
        step = model.step_state_rk4(x, tau, 0.0)  # dt 0: only the renormalised quaternion
        np.testing.assert_allclose(step[3:7], x[3:7] / np.linalg.norm(x[3:7]), rtol=1e-15)
        reference = model.state_derivative(x, tau)
        fast = np.array(model.float_derivative(x.tolist(), tau.tolist()))
        np.testing.assert_allclose(fast, reference, rtol=1e-12, atol=1e-12 * np.abs(
            reference).max())


def test_float_rk4_follows_the_matrix_form_over_a_long_tumbling_run(
        body_offset_cg: BodyParameters) -> None:
    model = SixDofModel(_unbalanced(body_offset_cg))
    x_fast = x_ref = model.state_from(np.array([1.0, -2.0, 3.0, 0.4, -0.3, 2.0]),
                                      np.array([0.5, -0.3, 0.2, 0.8, -0.6, 0.9]))
    max_roll_rad = 0.0
    for k in range(2000):  # 10 s of a varying wrench that rolls the vehicle over
        t_s = k * DT_S
        tau = np.array([30.0 * math.sin(0.5 * t_s), -10.0 * math.cos(0.3 * t_s),
                        15.0 * math.sin(0.7 * t_s), 12.0 * math.sin(0.4 * t_s),
                        -2.0 * math.cos(1.3 * t_s), 1.2 * math.sin(0.2 * t_s)])
        x_fast = model.step_state_rk4(x_fast, tau, DT_S)
        x_ref = _matrix_form_rk4(model, x_ref, tau, DT_S)
        max_roll_rad = max(max_roll_rad, abs(float(euler_from_quaternion(x_ref[3:7])[0])))
    np.testing.assert_allclose(x_fast, x_ref, rtol=1e-9, atol=1e-9)
    assert max_roll_rad > math.pi / 2
    assert np.linalg.norm(x_ref[7:]) > 0.1
