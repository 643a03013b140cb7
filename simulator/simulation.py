"""One simulated vehicle: held channel commands → thrusters → body wrench → 6-DOF motion.

This is the deterministic core, free of I/O and clocks: :meth:`Simulation.advance` moves the
simulation time on by whole integration steps, and the same calls in the same order always
give bit-identical states. The MAVLink side (:mod:`simulator.autopilot`) decides when to call it.

Per step of ``dt_s``: the output stage (:class:`simulator.commands.OutputStage`: the ArduSub
model, or the lenient held commands of the PX4 flavour) runs once, each thruster's ESC gets
what its output carries (no pulse: the ESC stops the motor, as at neutral); the thruster lag
advances with that PWM held; the body moves one RK4 step under ``tau = B f``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from simulator.commands import ChannelCommands, HeldCommandOutputs, OutputStage
from simulator.config import SimConfig
from simulator.dynamics import SixDofModel, rotation_matrix_q
from simulator.thrusters import ThrusterBank

__all__ = ["SimState", "Simulation", "wrap_pi"]

_log = logging.getLogger(__name__)

Vector = NDArray[np.float64]


@dataclass(frozen=True)
class SimState:
    """A snapshot of the simulation (arrays are copies)."""

    time_s: float
    eta: Vector  # [x y z (m, NED), phi theta psi (rad)]
    nu: Vector  # [u v w (m/s), p q r (rad/s)], body
    thrust_n: Vector  # per thruster, lagged
    tau_b: Vector  # B @ thrust_n, [X Y Z K M N]
    pwm_us: Vector  # pulse per thruster's output (µs; 0 = no pulse)
    armed: bool

    @property
    def depth_m(self) -> float:
        """Depth of CO (m, positive down)."""
        return float(self.eta[2])

    @property
    def heading_deg(self) -> float:
        """Heading in [0, 360) degrees."""
        heading = math.degrees(self.eta[5]) % 360.0
        return 0.0 if heading >= 360.0 else heading  # -1e-17 % 360 rounds to 360.0

    @property
    def speed_m_s(self) -> float:
        """Magnitude of the body linear velocity (m/s)."""
        return float(np.linalg.norm(self.nu[:3]))


def wrap_pi(angle_rad: float) -> float:
    """Angle wrapped into (-pi, pi]."""
    wrapped = math.remainder(angle_rad, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


class Simulation:
    """The vehicle of one :class:`SimConfig`, its thrusters and the channel commands it holds."""

    def __init__(self, config: SimConfig, *, armed: bool = True,
                 override_timeout_s: float | None = None,
                 outputs: OutputStage | None = None) -> None:
        """``outputs`` None: held commands (PX4 flavour) with ``override_timeout_s``, ``armed``."""
        self.config = config
        self.model = SixDofModel(config.body)
        self.battery = config.battery_schedule
        self.thrusters = ThrusterBank(
            config.vehicle, config.thrusters.time_constant_s, self.battery.voltage_v(0.0),
            config.thrust_scales,
        )
        if outputs is None:
            timeout_s = config.timing.override_timeout_s if override_timeout_s is None else (
                override_timeout_s)
            outputs = HeldCommandOutputs(ChannelCommands(timeout_s), self.thrusters.channels,
                                         config.vehicle.pwm_neutral_us, armed=armed)
        self.outputs = outputs
        self.dt_s = config.timing.dt_s
        self._steps = 0
        ini = config.initial
        eta0 = np.array(
            [*ini.position_ned_m, *(math.radians(a) for a in ini.attitude_deg)], dtype=np.float64
        )
        # integrated state [p_n, q, nu]; eta (Euler) is derived from it for output
        self._x: Vector = self.model.state_from(eta0, np.zeros(6, dtype=np.float64))
        self.outputs.update(0.0)
        self._pwm_us: Vector = self.applied_pwm_us()
        self._external_force_ned_n: Vector = np.zeros(3, dtype=np.float64)

    @property
    def armed(self) -> bool:
        """The autopilot's arming state (its output stage's)."""
        return self.outputs.armed

    @armed.setter
    def armed(self, value: bool) -> None:
        self.outputs.armed = value

    @property
    def commands(self) -> ChannelCommands:
        """The held commands of the lenient output stage (AttributeError for another stage)."""
        if not isinstance(self.outputs, HeldCommandOutputs):
            raise AttributeError("this simulation's outputs hold no ChannelCommands")
        return self.outputs.commands

    def set_external_force_ned(self, north_n: float, east_n: float, down_n: float) -> None:
        """A constant force (N, NED) on CO from now on, e.g. a tether tug; zeros remove it.

        It is rotated into the body frame at the start of each step and held over the step.
        """
        force = np.array([north_n, east_n, down_n], dtype=np.float64)
        if not np.all(np.isfinite(force)):
            raise ValueError("external force must be finite")
        self._external_force_ned_n = force

    @property
    def eta(self) -> Vector:
        """[x y z (m, NED), phi theta psi (rad)] (a new array)."""
        return self.model.eta_nu_of(self._x)[0]

    @property
    def nu(self) -> Vector:
        """[u v w (m/s), p q r (rad/s)], body (a new array)."""
        return self._x[7:].copy()

    @property
    def time_s(self) -> float:
        """Simulation time (s): integration steps taken × dt, exact and drift-free."""
        return self._steps * self.dt_s

    def applied_pwm_us(self) -> Vector:
        """The pulse each thruster's output carries now (µs; 0 = no pulse)."""
        return np.array([float(self.outputs.pulse_us(c)) for c in self.thrusters.channels],
                        dtype=np.float64)

    def channel_output_us(self, channel: int) -> int:
        """What an output channel carries (µs) for SERVO_OUTPUT_RAW; 0 = no pulse."""
        return self.outputs.pulse_us(channel)

    def advance(self, n_steps: int) -> None:
        """Integrate ``n_steps`` fixed steps of ``dt_s``."""
        neutral = float(self.config.vehicle.pwm_neutral_us)
        for _ in range(n_steps):
            self.outputs.update(self.time_s)
            self._pwm_us = self.applied_pwm_us()
            # an ESC without a pulse stops its motor: zero thrust, as at neutral
            esc_us = np.where(self._pwm_us == 0.0, neutral, self._pwm_us)
            tau = self.thrusters.wrench
            if self._external_force_ned_n.any():
                tau = tau.copy()
                tau[:3] += rotation_matrix_q(self._x[3:7]).T @ self._external_force_ned_n
            x = self.model.step_state_rk4(self._x, tau, self.dt_s)
            if not np.all(np.isfinite(x)):
                # cannot happen with validated parameters and bounded thrust; never publish NaN
                _log.error("sim: non-finite state at t=%.3f s; vehicle stopped", self.time_s)
                x = self._x.copy()
                x[7:] = 0.0
            self._x = x
            # the battery's voltage over this step (it drains on the simulation clock)
            self.thrusters.supply_voltage_v = self.battery.voltage_v(self.time_s)
            self.thrusters.step(esc_us, self.dt_s)
            self._steps += 1

    def state(self) -> SimState:
        """A snapshot of the current state."""
        return SimState(
            time_s=self.time_s,
            eta=self.eta,
            nu=self.nu,
            thrust_n=self.thrusters.thrust_n,
            tau_b=self.thrusters.wrench,
            pwm_us=self._pwm_us.copy(),
            armed=self.armed,
        )

    def ned_velocity_m_s(self) -> Vector:
        """Velocity of CO in NED (m/s)."""
        return np.asarray(rotation_matrix_q(self._x[3:7]) @ self._x[7:10], dtype=np.float64)
