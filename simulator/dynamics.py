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

Two forms of the same equations: :meth:`SixDofModel.state_derivative` writes them with the
matrices above (numpy), for reading and as the reference; :meth:`SixDofModel.step_state_rk4`,
which runs four derivatives per physics step, evaluates them on plain floats with the constant
products folded in at construction (``M`` and ``M^-1`` as rows, ``C(nu) nu`` written out by
Theorem 3.2, ``g`` from ``W r_g - B r_b``), because numpy's per-call cost on 3- and 6-vectors
is most of a model evaluation. The two agree to rounding (tests compare long runs).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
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
        self._kernel = _FloatKernel(self.m, self.m_inv, params)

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
        rhs = tau - self.coriolis(nu) @ nu - self.damping(nu) @ nu - self.restoring_r(r_nb)
        return np.asarray(self.m_inv @ rhs, dtype=np.float64)

    def state_derivative(self, x: Vector, tau: Vector) -> Vector:
        """x_dot for the integrated state x = [p_n (3), q (4), nu (6)], in matrix form.

        The reference for :meth:`step_state_rk4`, which evaluates the same on floats.
        """
        q, nu = x[3:7], x[7:]
        r_nb = rotation_matrix_q(q)
        return np.concatenate(
            (r_nb @ nu[:3], _quaternion_rate(q, nu[3:]), self._nu_dot(r_nb, nu, tau))
        )

    def step_state_rk4(self, x: Vector, tau: Vector, dt_s: float) -> Vector:
        """One classic RK4 step of the 13-element state with tau held; q renormalised."""
        x0: list[float] = np.asarray(x, dtype=np.float64).tolist()
        tau_f: list[float] = np.asarray(tau, dtype=np.float64).tolist()
        derivative = self.float_derivative
        h = 0.5 * dt_s
        k1 = derivative(x0, tau_f)
        k2 = derivative([a + h * b for a, b in zip(x0, k1, strict=True)], tau_f)
        k3 = derivative([a + h * b for a, b in zip(x0, k2, strict=True)], tau_f)
        k4 = derivative([a + dt_s * b for a, b in zip(x0, k3, strict=True)], tau_f)
        sixth = dt_s / 6.0
        out = [a + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
               for a, b1, b2, b3, b4 in zip(x0, k1, k2, k3, k4, strict=True)]
        e0, e1, e2, e3 = out[3:7]
        norm = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)
        out[3:7] = [e0 / norm, e1 / norm, e2 / norm, e3 / norm]
        return np.array(out, dtype=np.float64)

    def float_derivative(self, x: Sequence[float], tau: Sequence[float]) -> list[float]:
        """:meth:`state_derivative` on plain floats (13 and 6 in, 13 out), as RK4 runs it."""
        return self._kernel.derivative(x, tau)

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


class _FloatKernel:
    """x_dot of :meth:`SixDofModel.state_derivative` on plain floats (see the module docstring)."""

    def __init__(self, m: Vector, m_inv: Vector, params: BodyParameters) -> None:
        self._m = tuple(tuple(float(v) for v in row) for row in m)
        self._m_inv = tuple(tuple(float(v) for v in row) for row in m_inv)
        self._d_lin = tuple(float(v) for v in params.damping_linear)
        self._d_quad = tuple(float(v) for v in params.damping_quadratic)
        w_n, b_n = params.weight_n, params.buoyancy_n
        # force = (W - B) down_b, moment = r_g × W down_b + r_b × (-B down_b) = c × down_b
        self._net_weight_n = w_n - b_n
        self._moment_arm_nm = tuple(
            w_n * g - b_n * b for g, b in zip(params.r_g_b_m, params.r_b_b_m, strict=True))

    def derivative(self, x: Sequence[float], tau: Sequence[float]) -> list[float]:
        """x_dot (13 floats) of state ``x`` (13) under ``tau`` (6)."""
        _, _, _, e0, e1, e2, e3, u, v, w, p, q, r = x
        # R(q) = I + 2 e0 S(eps) + 2 S(eps)^2, with S(eps)^2 = eps epsᵀ - |eps|² I
        r00 = 1.0 - 2.0 * (e2 * e2 + e3 * e3)
        r01 = 2.0 * (e1 * e2 - e0 * e3)
        r02 = 2.0 * (e1 * e3 + e0 * e2)
        r10 = 2.0 * (e1 * e2 + e0 * e3)
        r11 = 1.0 - 2.0 * (e1 * e1 + e3 * e3)
        r12 = 2.0 * (e2 * e3 - e0 * e1)
        dx = 2.0 * (e1 * e3 - e0 * e2)  # third row: body components of NED down
        dy = 2.0 * (e2 * e3 + e0 * e1)
        dz = 1.0 - 2.0 * (e1 * e1 + e2 * e2)

        # a, b = the linear and angular parts of M nu (Theorem 3.2)
        m0, m1, m2, m3, m4, m5 = self._m
        a0 = m0[0] * u + m0[1] * v + m0[2] * w + m0[3] * p + m0[4] * q + m0[5] * r
        a1 = m1[0] * u + m1[1] * v + m1[2] * w + m1[3] * p + m1[4] * q + m1[5] * r
        a2 = m2[0] * u + m2[1] * v + m2[2] * w + m2[3] * p + m2[4] * q + m2[5] * r
        b0 = m3[0] * u + m3[1] * v + m3[2] * w + m3[3] * p + m3[4] * q + m3[5] * r
        b1 = m4[0] * u + m4[1] * v + m4[2] * w + m4[3] * p + m4[4] * q + m4[5] * r
        b2 = m5[0] * u + m5[1] * v + m5[2] * w + m5[3] * p + m5[4] * q + m5[5] * r

        dl0, dl1, dl2, dl3, dl4, dl5 = self._d_lin
        dq0, dq1, dq2, dq3, dq4, dq5 = self._d_quad
        wb = self._net_weight_n
        cx, cy, cz = self._moment_arm_nm
        t0, t1, t2, t3, t4, t5 = tau
        # rhs = tau - C(nu) nu - D(nu) nu - g(eta); C(nu) nu = [nu_2 × a; nu_2 × b + nu_1 × a]
        s0 = t0 - (q * a2 - r * a1) - (dl0 + dq0 * abs(u)) * u + wb * dx
        s1 = t1 - (r * a0 - p * a2) - (dl1 + dq1 * abs(v)) * v + wb * dy
        s2 = t2 - (p * a1 - q * a0) - (dl2 + dq2 * abs(w)) * w + wb * dz
        s3 = (t3 - (q * b2 - r * b1 + v * a2 - w * a1) - (dl3 + dq3 * abs(p)) * p
              + (cy * dz - cz * dy))
        s4 = (t4 - (r * b0 - p * b2 + w * a0 - u * a2) - (dl4 + dq4 * abs(q)) * q
              + (cz * dx - cx * dz))
        s5 = (t5 - (p * b1 - q * b0 + u * a1 - v * a0) - (dl5 + dq5 * abs(r)) * r
              + (cx * dy - cy * dx))

        n0, n1, n2, n3, n4, n5 = self._m_inv
        return [
            r00 * u + r01 * v + r02 * w,
            r10 * u + r11 * v + r12 * w,
            dx * u + dy * v + dz * w,
            0.5 * (-e1 * p - e2 * q - e3 * r),
            0.5 * (e0 * p - e3 * q + e2 * r),
            0.5 * (e3 * p + e0 * q - e1 * r),
            0.5 * (-e2 * p + e1 * q + e0 * r),
            n0[0] * s0 + n0[1] * s1 + n0[2] * s2 + n0[3] * s3 + n0[4] * s4 + n0[5] * s5,
            n1[0] * s0 + n1[1] * s1 + n1[2] * s2 + n1[3] * s3 + n1[4] * s4 + n1[5] * s5,
            n2[0] * s0 + n2[1] * s1 + n2[2] * s2 + n2[3] * s3 + n2[4] * s4 + n2[5] * s5,
            n3[0] * s0 + n3[1] * s1 + n3[2] * s2 + n3[3] * s3 + n3[4] * s4 + n3[5] * s5,
            n4[0] * s0 + n4[1] * s1 + n4[2] * s2 + n4[3] * s3 + n4[4] * s4 + n4[5] * s5,
            n5[0] * s0 + n5[1] * s1 + n5[2] * s2 + n5[3] * s3 + n5[4] * s4 + n5[5] * s5,
        ]
