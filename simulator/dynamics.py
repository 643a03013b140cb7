"""Six-degree-of-freedom rigid-body model of an ROV in Fossen's notation (pure numpy).

The vehicle obeys (Fossen 2011, *Handbook of Marine Craft Hydrodynamics and Motion Control*,
ch. 7.5, the 6-DOF equations of motion of an underwater vehicle)::

    p_dot = R(q) nu_1,   q_dot = T(q) nu_2
    M nu_dot + C(nu) nu + D(nu) nu + g(eta) = tau

- ``eta = [x, y, z, phi, theta, psi]``: NED position (m) and ZYX Euler angles (rad) of the body,
  the interface of this module; inside, attitude is integrated as a unit quaternion
  ``q = [eta_q, eps_1, eps_2, eps_3]`` (ch. 2.2.2), so that a vehicle that tumbles (a small
  metacentric height lets hard sway roll it over) meets no Euler singularity at theta = ±90°.
  The integrated state is ``x = [p_n (3), q (4), nu (6)]``.
- ``nu = [u, v, w, p, q, r]``: body-fixed linear (m/s) and angular (rad/s) velocity, body frame
  x forward, y starboard, z down, origin at the geometry reference point CO of the vehicle file.
- ``tau = [X, Y, Z, K, M, N]``: applied body wrench (N, N·m).
- ``M = M_RB + M_A``: rigid-body mass with the centre of gravity offset ``r_g`` (ch. 3.3) plus
  diagonal added mass.
- ``C(nu) = C_RB(nu) + C_A(nu)``: Coriolis and centripetal terms, both from the velocity-independent
  parametrisation of Theorem 3.2 (ch. 3.3), which is skew-symmetric for any symmetric positive
  mass matrix, so it does no work.
- ``D(nu)``: linear plus quadratic diagonal damping (ch. 6.4).
- ``g(eta)``: restoring forces of weight at CG and buoyancy at CB (ch. 4.1), computed as the body
  components of the NED forces so that any attitude is handled.
- ``R(q) = I + 2 eta_q S(eps) + 2 S(eps)^2`` and ``T(q) = ½ [-epsᵀ; eta_q I + S(eps)]``
  (ch. 2.2.2); :func:`attitude_transform` keeps the Euler-angle form for reference.

Integration is fixed-step classic Runge–Kutta 4 with tau held over the step (zero-order hold);
the quaternion is renormalised after each step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "BodyParameters",
    "SixDofModel",
    "attitude_transform",
    "euler_from_quaternion",
    "quaternion_from_euler",
    "rotation_matrix",
    "rotation_matrix_q",
    "skew",
]

Vector = NDArray[np.float64]
Triple = tuple[float, float, float]
Sextuple = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class BodyParameters:
    """Mass, geometry and hydrodynamic coefficients of one vehicle (SI units).

    Added mass and damping are given as positive magnitudes in DOF order [X Y Z K M N]:
    ``added_mass[0]`` is -X_u_dot (kg), ``damping_linear[0]`` is -X_u (N·s/m),
    ``damping_quadratic[0]`` is -X_u|u| (N·s²/m²), and so on for the rotational DOFs
    (kg·m², N·m·s/rad, N·m·s²/rad²).
    """

    mass_kg: float
    volume_m3: float
    rho_kg_m3: float
    g_m_s2: float
    r_g_b_m: Triple
    r_b_b_m: Triple
    inertia_cg_kg_m2: Triple
    added_mass: Sextuple
    damping_linear: Sextuple
    damping_quadratic: Sextuple

    @property
    def weight_n(self) -> float:
        """W = m g (N)."""
        return self.mass_kg * self.g_m_s2

    @property
    def buoyancy_n(self) -> float:
        """B = rho g V (N)."""
        return self.rho_kg_m3 * self.g_m_s2 * self.volume_m3


def skew(a: Vector) -> Vector:
    """Cross-product matrix S(a) with S(a) b = a × b (Fossen 2011, ch. 2.1)."""
    return np.array(
        [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]], dtype=np.float64
    )


def rotation_matrix(phi_rad: float, theta_rad: float, psi_rad: float) -> Vector:
    """R_b^n: body → NED rotation for ZYX Euler angles (Fossen 2011, ch. 2.2.1)."""
    cphi, sphi = np.cos(phi_rad), np.sin(phi_rad)
    cth, sth = np.cos(theta_rad), np.sin(theta_rad)
    cpsi, spsi = np.cos(psi_rad), np.sin(psi_rad)
    return np.array(
        [
            [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
            [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
            [-sth, cth * sphi, cth * cphi],
        ],
        dtype=np.float64,
    )


def attitude_transform(phi_rad: float, theta_rad: float) -> Vector:
    """T(Theta): body rates [p q r] → Euler-angle rates (Fossen 2011, ch. 2.2.1)."""
    cphi, sphi = np.cos(phi_rad), np.sin(phi_rad)
    cth, tth = np.cos(theta_rad), np.tan(theta_rad)
    return np.array(
        [[1.0, sphi * tth, cphi * tth], [0.0, cphi, -sphi], [0.0, sphi / cth, cphi / cth]],
        dtype=np.float64,
    )


def quaternion_from_euler(phi_rad: float, theta_rad: float, psi_rad: float) -> Vector:
    """Unit quaternion [eta, eps1, eps2, eps3] of ZYX Euler angles (Fossen 2011, ch. 2.2.3)."""
    cr, sr = np.cos(0.5 * phi_rad), np.sin(0.5 * phi_rad)
    cp, sp = np.cos(0.5 * theta_rad), np.sin(0.5 * theta_rad)
    cy, sy = np.cos(0.5 * psi_rad), np.sin(0.5 * psi_rad)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        dtype=np.float64,
    )


def euler_from_quaternion(q: Vector) -> Vector:
    """ZYX Euler angles [phi, theta, psi] (rad) of a unit quaternion (Fossen 2011, ch. 2.2.3)."""
    e0, e1, e2, e3 = q
    phi = np.arctan2(2.0 * (e0 * e1 + e2 * e3), 1.0 - 2.0 * (e1 * e1 + e2 * e2))
    theta = np.arcsin(np.clip(2.0 * (e0 * e2 - e3 * e1), -1.0, 1.0))
    psi = np.arctan2(2.0 * (e0 * e3 + e1 * e2), 1.0 - 2.0 * (e2 * e2 + e3 * e3))
    return np.array([phi, theta, psi], dtype=np.float64)


def rotation_matrix_q(q: Vector) -> Vector:
    """R_b^n of a unit quaternion: I + 2 eta S(eps) + 2 S(eps)^2 (Fossen 2011, ch. 2.2.2)."""
    s_eps = skew(q[1:])
    return np.asarray(np.eye(3) + 2.0 * q[0] * s_eps + 2.0 * s_eps @ s_eps, dtype=np.float64)


def _quaternion_rate(q: Vector, omega: Vector) -> Vector:
    """q_dot = T(q) omega (Fossen 2011, ch. 2.2.2)."""
    e0, e1, e2, e3 = q
    p, r_q, r = omega
    return 0.5 * np.array(
        [
            -e1 * p - e2 * r_q - e3 * r,
            e0 * p - e3 * r_q + e2 * r,
            e3 * p + e0 * r_q - e1 * r,
            -e2 * p + e1 * r_q + e0 * r,
        ],
        dtype=np.float64,
    )


def _cross(a: Vector, b: Vector) -> Vector:
    """a × b for 3-vectors; np.cross costs more than the whole rest of a model evaluation."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]],
        dtype=np.float64,
    )


def _coriolis_from_mass(mass: Vector, nu: Vector) -> Vector:
    """C(nu) of Theorem 3.2 (Fossen 2011, ch. 3.3) for a symmetric 6×6 mass matrix."""
    nu1, nu2 = nu[:3], nu[3:]
    a = mass[:3, :3] @ nu1 + mass[:3, 3:] @ nu2
    b = mass[3:, :3] @ nu1 + mass[3:, 3:] @ nu2
    c = np.zeros((6, 6), dtype=np.float64)
    c[:3, 3:] = -skew(a)
    c[3:, :3] = -skew(a)
    c[3:, 3:] = -skew(b)
    return c


class SixDofModel:
    """The Fossen model of one vehicle; stateless, so one instance serves any number of runs."""

    def __init__(self, params: BodyParameters) -> None:
        self.params = params
        m = params.mass_kg
        r_g = np.asarray(params.r_g_b_m, dtype=np.float64)
        s_rg = skew(r_g)
        # Parallel-axis theorem moves the inertia from CG to CO (Fossen 2011, ch. 3.3).
        inertia_o = np.diag(np.asarray(params.inertia_cg_kg_m2, dtype=np.float64)) - m * s_rg @ s_rg
        m_rb = np.zeros((6, 6), dtype=np.float64)
        m_rb[:3, :3] = m * np.eye(3)
        m_rb[:3, 3:] = -m * s_rg
        m_rb[3:, :3] = m * s_rg
        m_rb[3:, 3:] = inertia_o
        self.m_rb: Vector = m_rb
        self.m_a: Vector = np.diag(np.asarray(params.added_mass, dtype=np.float64))
        self.m: Vector = m_rb + self.m_a
        self.m_inv: Vector = np.asarray(np.linalg.inv(self.m), dtype=np.float64)
        self._d_lin = np.asarray(params.damping_linear, dtype=np.float64)
        self._d_quad = np.asarray(params.damping_quadratic, dtype=np.float64)
        self._r_g = r_g
        self._r_b = np.asarray(params.r_b_b_m, dtype=np.float64)

    def coriolis(self, nu: Vector) -> Vector:
        """C(nu) = C_RB(nu) + C_A(nu) (6×6)."""
        return _coriolis_from_mass(self.m_rb, nu) + _coriolis_from_mass(self.m_a, nu)

    def damping(self, nu: Vector) -> Vector:
        """D(nu) = D_lin + D_quad |nu| (6×6, diagonal)."""
        return np.diag(self._d_lin + self._d_quad * np.abs(nu))

    def restoring(self, eta: Vector) -> Vector:
        """g(eta): restoring force (6,) of weight and buoyancy (Fossen 2011, ch. 4.1)."""
        return self.restoring_r(rotation_matrix(eta[3], eta[4], eta[5]))

    def restoring_r(self, r_nb: Vector) -> Vector:
        """g for the body → NED rotation matrix ``r_nb``."""
        down_b = r_nb[2, :]  # third row of R = body components of the NED down axis
        f_g = self.params.weight_n * down_b
        f_b = -self.params.buoyancy_n * down_b
        force = f_g + f_b
        moment = _cross(self._r_g, f_g) + _cross(self._r_b, f_b)
        return -np.concatenate((force, moment))

    def eta_dot(self, eta: Vector, nu: Vector) -> Vector:
        """J(eta) nu: NED velocity (m/s) and Euler-angle rates (rad/s)."""
        out = np.empty(6, dtype=np.float64)
        out[:3] = rotation_matrix(eta[3], eta[4], eta[5]) @ nu[:3]
        out[3:] = attitude_transform(eta[3], eta[4]) @ nu[3:]
        return out

    def nu_dot(self, eta: Vector, nu: Vector, tau: Vector) -> Vector:
        """Body acceleration M^-1 (tau - C nu - D nu - g) (m/s², rad/s²)."""
        return self._nu_dot(rotation_matrix(eta[3], eta[4], eta[5]), nu, tau)

    def _nu_dot(self, r_nb: Vector, nu: Vector, tau: Vector) -> Vector:
        # C(nu) nu written out (Theorem 3.2) and D(nu) nu as a product of diagonals: the matrix
        # forms above are for inspection; this runs 4 times per RK4 step.
        m = self.m
        nu1, nu2 = nu[:3], nu[3:]
        a = m[:3, :3] @ nu1 + m[:3, 3:] @ nu2
        b = m[3:, :3] @ nu1 + m[3:, 3:] @ nu2
        c_nu = np.concatenate((-_cross(a, nu2), -_cross(a, nu1) - _cross(b, nu2)))
        d_nu = (self._d_lin + self._d_quad * np.abs(nu)) * nu
        rhs = tau - c_nu - d_nu - self.restoring_r(r_nb)
        return np.asarray(self.m_inv @ rhs, dtype=np.float64)

    def state_derivative(self, x: Vector, tau: Vector) -> Vector:
        """x_dot for the integrated state x = [p_n (3), q (4), nu (6)]."""
        q, nu = x[3:7], x[7:]
        r_nb = rotation_matrix_q(q)
        return np.concatenate(
            (r_nb @ nu[:3], _quaternion_rate(q, nu[3:]), self._nu_dot(r_nb, nu, tau))
        )

    def step_state_rk4(self, x: Vector, tau: Vector, dt_s: float) -> Vector:
        """One classic RK4 step of the 13-element state with tau held; q renormalised."""
        tau = np.asarray(tau, dtype=np.float64)
        k1 = self.state_derivative(x, tau)
        k2 = self.state_derivative(x + 0.5 * dt_s * k1, tau)
        k3 = self.state_derivative(x + 0.5 * dt_s * k2, tau)
        k4 = self.state_derivative(x + dt_s * k3, tau)
        out = x + dt_s / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        out[3:7] /= np.linalg.norm(out[3:7])
        return np.asarray(out, dtype=np.float64)

    @staticmethod
    def state_from(eta: Vector, nu: Vector) -> Vector:
        """The 13-element state of Euler pose ``eta`` and velocity ``nu``."""
        return np.concatenate((eta[:3], quaternion_from_euler(eta[3], eta[4], eta[5]), nu))

    @staticmethod
    def eta_nu_of(x: Vector) -> tuple[Vector, Vector]:
        """(eta with Euler angles, nu) of a 13-element state."""
        return np.concatenate((x[:3], euler_from_quaternion(x[3:7]))), x[7:].copy()

    def step_rk4(
        self, eta: Vector, nu: Vector, tau: Vector, dt_s: float
    ) -> tuple[Vector, Vector]:
        """One RK4 step of dt_s seconds with tau held constant; returns new (eta, nu).

        Attitude goes through the quaternion state, so the Euler angles come back wrapped:
        phi, psi in (-pi, pi], theta in [-pi/2, pi/2].
        """
        return self.eta_nu_of(self.step_state_rk4(self.state_from(eta, nu), tau, dt_s))

    def kinetic_energy_j(self, nu: Vector) -> float:
        """½ nuᵀ M nu (J), rigid body plus added mass."""
        return float(0.5 * nu @ self.m @ nu)

    def potential_energy_j(self, eta: Vector) -> float:
        """Potential of weight and buoyancy (J) relative to CO at the NED origin, upright."""
        r_nb = rotation_matrix(eta[3], eta[4], eta[5])
        z_g = eta[2] + (r_nb @ self._r_g)[2]
        z_b = eta[2] + (r_nb @ self._r_b)[2]
        # z is down: weight loses potential going down, buoyancy gains it.
        return float(-self.params.weight_n * z_g + self.params.buoyancy_n * z_b)
