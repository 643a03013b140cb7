"""The height of the horizontal thrusters above or below the centre of mass, learned in flight.

A horizontal force acting off the centre of mass turns the vehicle: the four horizontals of a
BlueROV2 share one plane, so a body force (X, Y) from them yields ``K = −z·Y`` and ``M = z·X``
(Fossen 2011, §2.2: ``r × f``), z their height along body down. The allocator takes z from the
vehicle file and cancels that moment with the vertical thrusters. When the vehicle's z is not the
file's (ballast, a payload, a tether's pull point, the Heavy kit, or a plant with no such arm at
all, as ArduPilot SITL's), the error ``a = z_true − z_file`` leaves a moment

    K_d = −a·Y,    M_d = a·X

that the roll and pitch loops take out only as fast as their integrators move (seconds), so the
vehicle tilts with every change of surge or sway. Once ``a`` is known it is cancelled at once:
the loops add ``a·Y`` to K and ``−a·X`` to M, with the pilot's horizontal force of that cycle
at the fraction the allocator produced of it the cycle before (all of it unless saturated).

Learned by recursive least squares with exponential forgetting (Åström & Wittenmark, *Adaptive
Control*, 2nd ed. 1995, §2.2) from the moment the levelling loops supply when the vehicle is
steady (small body rates for a while, not far from level, the loop not at a saturation): then
that moment balances the disturbance. Any steady moment that goes with the horizontal force is
learned with it: on a buoyant vehicle rising in STABILIZE while it sways, the added mass's Munk
moment (Fossen 2011 §6.3, K from v·w) reads as about a centimetre of arm. That is the moment of
that flight, cancelled as long as it lasts; forgetting follows a change of flight. One sample
is one row per levelling loop that runs::

    u_K = c_K + a·Y        u_M = c_M − a·X

with ``c_K``, ``c_M`` the steady trim (a lateral centre of mass, a tether), which the loops'
integrators hold anyway but which must not be read as ``a``. One ``a`` for both axes (one
plane), so the forward flight of a DEPTH HOLD teaches the sway of a later STABILIZE. The
estimate is bounded (``arm_max_m``); its covariance is capped at the prior so that a long
hover without horizontal force does not wind it up. The controller moves each change of the
estimate out of the integrators into the feed-forward in the same cycle (:meth:`observe` returns
it), so learning never steps the total moment.

The same learning serves a second imbalance (:class:`YawBalance`): thrusters that push harder
(or softer) in reverse than the vehicle file's curve says. Thrust along a diagonal (surge and
sway together) runs one horizontal forward and one in reverse on different yaw arms; an error in
the reverse branch alone then turns the vehicle (ArduPilot SITL's thrusters push as hard in
reverse as forward, a T200 about 22 % less). The moment is ``N_d = b·S`` with ``S`` the yaw
moment the allocator planned for the thrusters it runs in reverse and ``b`` the relative error
of their thrust (0.29 on SITL's vehicle flown with a T200 file). The heading loop's steady
moment in HOLD reads ``u_N = c_N − b·S``; the loop adds ``−b·S`` from then on, for whatever
``S`` the allocator plans, so the next diagonal flight does not turn the vehicle.
"""

from __future__ import annotations

import math

__all__ = ["ArmEstimate", "YawBalance"]

# Prior standard deviations: the trims (N·m) and the arm error (m); the residual of one row (N·m).
_SIGMA_TRIM_NM = 4.0
_SIGMA_ARM_M = 0.05
_SIGMA_ROW_NM = 1.0
# A sample counts once the vehicle has been steady this long (a passing lull in a manoeuvre
# is no steady flight), and the estimate moves by no more than this rate (m/s).
STEADY_FOR_S = 0.5
_MAX_SLEW_M_S = 0.2
# Samples are taken only while the vehicle is this steady.
STEADY_RATE_RAD_S = 0.05
# Tilted, the restoring moment adds to what the loops supply; it shrinks as the feed-forward
# brings the vehicle level, so a tilt this large still teaches the right sign and most of it.
STEADY_TILT_RAD = math.radians(15.0)
# Horizontal force below this (N) says nothing about the arm: only the trims learn from it.
_MIN_FORCE_N = 5.0


class ArmEstimate:
    """``a`` (m) and the two trims, from the levelling loops' steady moments (module docstring).

    ``time_constant_s``: the forgetting horizon (0: learning off, ``a`` stays 0); ``bound_m``:
    the largest ``|a|`` believed.
    """

    def __init__(self, time_constant_s: float, bound_m: float) -> None:
        self.time_constant_s = float(time_constant_s)
        self.bound_m = float(bound_m)
        self._rls = _Rls((_SIGMA_TRIM_NM**2, _SIGMA_TRIM_NM**2, _SIGMA_ARM_M**2))
        self._theta = self._rls.theta  # c_K, c_M, a
        self.samples = 0

    def reset(self) -> None:
        """Forget everything learned (a new vehicle)."""
        self._rls.reset()
        self.samples = 0

    def configure(self, time_constant_s: float, bound_m: float) -> None:
        """New tuning; what was learned is kept (within the new bound)."""
        self.time_constant_s, self.bound_m = float(time_constant_s), float(bound_m)
        self._theta[2] = min(max(self._theta[2], -self.bound_m), self.bound_m)
        if self.time_constant_s <= 0.0:
            self.reset()

    def seed(self, arm_m: float) -> None:
        """Start from ``arm_m`` (what an earlier flight learned), within the bound."""
        if math.isfinite(arm_m):
            self._theta[2] = min(max(float(arm_m), -self.bound_m), self.bound_m)

    @property
    def arm_m(self) -> float:
        """The arm error in use (m, positive: the horizontals lower than the file says)."""
        return self._theta[2] if self.time_constant_s > 0.0 else 0.0

    def feed_forward(self, x_n: float, y_n: float) -> tuple[float, float]:
        """(K, M) to add for a horizontal force (X, Y) of the horizontals (N·m)."""
        a = self.arm_m
        return a * y_n, -a * x_n

    def observe(self, dt_s: float, x_n: float, y_n: float, k_nm: float | None,
                m_nm: float | None) -> float:
        """One steady sample: the horizontals' force (X, Y) produced and the whole moment each
        levelling loop supplied (feed-forward included; None: that loop did not run or is not
        steady). Returns the change of ``a`` (m), which the caller hands over (see module)."""
        if self.time_constant_s <= 0.0 or dt_s <= 0.0 or (k_nm is None and m_nm is None):
            return 0.0
        before = self._theta[2]
        self._rls.forget(math.exp(-dt_s / self.time_constant_s))
        informative = math.hypot(x_n, y_n) >= _MIN_FORCE_N
        if k_nm is not None:
            self._rls.row((1.0, 0.0, y_n if informative else 0.0), k_nm)
        if m_nm is not None:
            self._rls.row((0.0, 1.0, -x_n if informative else 0.0), m_nm)
        slew = _MAX_SLEW_M_S * dt_s
        self._theta[2] = min(max(self._theta[2], before - slew, -self.bound_m),
                             before + slew, self.bound_m)
        self.samples += 1
        return self._theta[2] - before


# Prior standard deviation of the reverse thrust's relative error; the largest believed.
_SIGMA_BALANCE = 0.2
BALANCE_MAX = 0.5
# The reverse-running thrusters' yaw moment below this (N·m) says nothing about their thrust.
_MIN_REVERSE_NM = 1.0
_MAX_SLEW_PER_S = 0.5


class YawBalance:
    """``b``, the reverse thrust's relative error, and the yaw trim ``c_N``, from the heading
    loop's steady moment in HOLD against ``S``, the planned yaw moment of the thrusters run in
    reverse (module docstring). ``time_constant_s`` 0: learning off, ``b`` stays 0."""

    def __init__(self, time_constant_s: float) -> None:
        self.time_constant_s = float(time_constant_s)
        self._rls = _Rls((_SIGMA_TRIM_NM**2, _SIGMA_BALANCE**2))
        self._theta = self._rls.theta  # c_N, b
        self.samples = 0

    def reset(self) -> None:
        """Forget everything learned (a new vehicle)."""
        self._rls.reset()
        self.samples = 0

    def configure(self, time_constant_s: float) -> None:
        """New horizon; what was learned is kept (0: forgotten, learning off)."""
        self.time_constant_s = float(time_constant_s)
        if self.time_constant_s <= 0.0:
            self.reset()

    def seed(self, balance: float) -> None:
        """Start from ``balance`` (what an earlier flight learned), within the bound."""
        if math.isfinite(balance):
            self._theta[1] = -min(max(float(balance), -BALANCE_MAX), BALANCE_MAX)

    @property
    def balance(self) -> float:
        """The relative error in use (positive: the thrusters push harder in reverse than the
        file says)."""
        return -self._theta[1] if self.time_constant_s > 0.0 else 0.0

    def feed_forward(self, reverse_yaw_nm: float) -> float:
        """N (N·m) to add while the reverse-running thrusters plan ``reverse_yaw_nm``."""
        return -self.balance * reverse_yaw_nm

    def observe(self, dt_s: float, reverse_yaw_nm: float, n_nm: float) -> float:
        """One steady sample: ``S`` of the allocation and the whole moment the heading loop
        supplied (feed-forward included). Returns the change of the feed-forward's factor
        (N·m per N·m of ``S``), which the caller moves out of the integrator."""
        if self.time_constant_s <= 0.0 or dt_s <= 0.0:
            return 0.0
        before = self._theta[1]
        self._rls.forget(math.exp(-dt_s / self.time_constant_s))
        informative = abs(reverse_yaw_nm) >= _MIN_REVERSE_NM
        self._rls.row((1.0, reverse_yaw_nm if informative else 0.0), n_nm)
        slew = _MAX_SLEW_PER_S * dt_s
        self._theta[1] = min(max(self._theta[1], before - slew, -BALANCE_MAX),
                             before + slew, BALANCE_MAX)
        self.samples += 1
        return self._theta[1] - before


class _Rls:
    """Recursive least squares with exponential forgetting, the covariance capped at the
    prior (``prior``: the parameters' prior variances; one row's residual variance 1 N·m²)."""

    def __init__(self, prior: tuple[float, ...]) -> None:
        self._prior = prior
        n = len(prior)
        self.theta = [0.0] * n
        self._p = [[prior[i] if i == j else 0.0 for j in range(n)] for i in range(n)]

    def reset(self) -> None:
        n = len(self._prior)
        self.theta[:] = [0.0] * n
        self._p = [[self._prior[i] if i == j else 0.0 for j in range(n)] for i in range(n)]

    def forget(self, lam: float) -> None:
        p, n = self._p, len(self._prior)
        for i in range(n):
            for j in range(n):
                p[i][j] /= lam
        for i, cap in enumerate(self._prior):  # no wind-up beyond the prior
            if p[i][i] > cap:
                s = math.sqrt(cap / p[i][i])
                for j in range(n):
                    p[i][j] *= s
                    p[j][i] *= s

    def row(self, phi: tuple[float, ...], u: float) -> None:
        p, theta, n = self._p, self.theta, len(self._prior)
        p_phi = [sum(p[i][j] * phi[j] for j in range(n)) for i in range(n)]
        denominator = _SIGMA_ROW_NM**2 + sum(phi[i] * p_phi[i] for i in range(n))
        gain = [v / denominator for v in p_phi]
        residual = u - sum(phi[i] * theta[i] for i in range(n))
        for i in range(n):
            theta[i] += gain[i] * residual
        for i in range(n):
            for j in range(n):
                p[i][j] -= gain[i] * p_phi[j]
