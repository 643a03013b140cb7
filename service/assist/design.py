"""The assists' loop gains, designed from the vehicle's dynamics and the real sensing, with
their stability margins.

Each assist axis (depth, roll, pitch, heading) is, near its hold point, a second-order plant
driven through the thrusters and seen through the autopilot's telemetry::

    J·x'' + b·x' + k·x = u(t − τ) filtered by the thrusters' lag 1/(1 + T_m·s)

- ``J``: the axis's inertia as the loop sees it, rigid plus added (kg for depth, kg·m² for the
  rotations; Fossen 2011, ch. 6.3, added mass);
- ``b``: linear damping (the quadratic term gives none at rest, so a hold cannot count on it);
- ``k``: restoring stiffness (roll and pitch: W·BG, the metacentric moment; 0 for depth and
  heading);
- ``τ``: the loop's dead time: half the measurement's period (the sample is held until the next
  one), the link latency, half the control period (the command is held over the period), and the
  autopilot's own output delay (our script's 5 ms loop).

The controller is the PI-D of :mod:`service.assist.pid`: ``u = kp·e + ki·∫e − kd·x'``, the
derivative on the measured rate, so its loop transfer is ``C(s) = kp + ki/s + kd·s``, with the
rate measurement's own filter (the gyro's, the depth tracker's) as a first-order lag on ``kd·s``.

**Design rule** (the same for every axis; Åström & Murray, *Feedback Systems*, 2nd ed., 2021,
ch. 11.4 loop shaping and ch. 10.3 margins): the crossover ``ω_c`` sets the derivative gain,
``kd = J·ω_c`` (the loop is a rate loop of bandwidth ω_c on the inertia), the proportional zero
sits a factor :data:`P_ZERO_RATIO` below it (``kp = kd·ω_c/3``) and the integral zero a factor
:data:`I_ZERO_RATIO` below that (``ki = kp·ω_c/12``), which leaves the phase of a PD at the
crossover. ``ω_c`` is the largest of a grid for which the nominal loop keeps
:data:`GAIN_MARGIN_DB` of gain margin, :data:`PHASE_MARGIN_DEG` of phase margin and
:data:`GAIN_REDUCTION_DB` of gain-reduction margin (the conditionally stable low end of a
PID on an integrating plant). Those margins are chosen above the textbook 6-10 dB and 45°
because the vehicle is not known to better than a factor of 3-4 in thrust per N·m of inertia
(ArduSub SITL's vehicle against our model, ``docs/assist.md`` §6): 14 dB keeps a plant 5 times
more responsive stable, 16 dB of reduction one 6 times less responsive.

Because every gain is ``J`` times a rate, a heavier or lighter vehicle (the vehicle file's
``dynamics``) gets the same closed loop: :func:`inertia_scale` gives the factor by which the
reference vehicle's gains are multiplied.

The margins are read off a logarithmic frequency sweep of the loop transfer (evaluated in one
numpy pass), phase unwrapped, up to the control loop's Nyquist frequency.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from allocator import VehicleDynamics
from service.assist.errors import AssistError

__all__ = [
    "ATTITUDE_TIMING",
    "AXES",
    "DEPTH_TIMING",
    "DEPTH_TIMING_MEASURED_RATE",
    "GAIN_MARGIN_DB",
    "GAIN_REDUCTION_DB",
    "I_ZERO_RATIO",
    "PHASE_MARGIN_DEG",
    "P_ZERO_RATIO",
    "REFERENCE_DYNAMICS",
    "AxisPlant",
    "LoopTiming",
    "Margins",
    "PidDesign",
    "axis_inertias",
    "axis_plants",
    "design_axis",
    "gain_scales",
    "gains_for_crossover",
    "loop_margins",
    "loop_transfer",
    "measured_rate_boost",
    "reference_design",
    "sensing_ratio",
]

P_ZERO_RATIO = 3.0  # kp = kd·ω_c / P_ZERO_RATIO
I_ZERO_RATIO = 6.0  # ki = kp·ω_c / I_ZERO_RATIO
GAIN_MARGIN_DB = 12.0
PHASE_MARGIN_DEG = 45.0
GAIN_REDUCTION_DB = 12.0
_SWEEP_POINTS = 1500


@dataclass(frozen=True)
class AxisPlant:
    """One axis near its hold point: ``J·x'' + b·x' + k·x = u``, thrust lagged by ``lag_s``."""

    inertia: float  # J: kg (depth) or kg·m² (rotations), rigid + added
    damping: float = 0.0  # b: N·s/m or N·m·s/rad
    stiffness: float = 0.0  # k: N/m or N·m/rad
    lag_s: float = 0.0  # the thrusters' first-order time constant, s

    def __post_init__(self) -> None:
        if not (math.isfinite(self.inertia) and self.inertia > 0.0):
            raise AssistError(f"axis plant inertia: must be finite and > 0, got {self.inertia!r}")
        for name in ("damping", "stiffness", "lag_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise AssistError(f"axis plant {name}: must be finite and >= 0, got {value!r}")

    def scaled(self, gain: float) -> AxisPlant:
        """The same axis with ``gain`` times the thrust per unit of inertia (for margins)."""
        return AxisPlant(self.inertia / gain, self.damping / gain, self.stiffness / gain,
                         self.lag_s)


@dataclass(frozen=True)
class LoopTiming:
    """How the loop sees and drives the axis (s)."""

    sample_period_s: float  # the measurement's period (ATTITUDE, depth)
    latency_s: float  # from the autopilot's measurement to the daemon
    control_period_s: float  # the daemon's output period (OUT_RATE_HZ)
    output_delay_s: float = 0.005  # the autopilot's script loop applying the command
    rate_filter_s: float = 0.0  # the rate measurement's filter time constant

    @property
    def dead_time_s(self) -> float:
        """The loop's dead time: sample and command each held half a period on average."""
        return (0.5 * self.sample_period_s + self.latency_s + 0.5 * self.control_period_s
                + self.output_delay_s)


@dataclass(frozen=True)
class PidDesign:
    """Designed gains of one axis (output units of the axis) and the crossover they aim at."""

    kp: float
    ki: float
    kd: float
    crossover_rad_s: float


@dataclass(frozen=True)
class Margins:
    """Stability margins of one loop (Åström & Murray 2021, ch. 10.3)."""

    gain_margin_db: float  # more loop gain tolerated before instability (inf: any)
    gain_reduction_db: float  # less loop gain tolerated (inf: any)
    phase_margin_deg: float
    crossover_rad_s: float  # where |L| = 1 (0: never reaches 1)

    def meets(self, gain_db: float, phase_deg: float, reduction_db: float) -> bool:
        """Whether every margin is at least the given one."""
        return (self.gain_margin_db >= gain_db and self.phase_margin_deg >= phase_deg
                and self.gain_reduction_db >= reduction_db)


def loop_transfer(plant: AxisPlant, timing: LoopTiming, kp: float, ki: float, kd: float,
                  w_rad_s: float) -> complex:
    """L(jω) = C(jω)·P(jω): controller, thrust lag, dead time and the axis."""
    return complex(_loop_transfer(plant, timing, kp, ki, kd, np.array([w_rad_s]))[0])


def _loop_transfer(plant: AxisPlant, timing: LoopTiming, kp: float, ki: float, kd: float,
                   w_rad_s: NDArray[np.float64]) -> NDArray[np.complex128]:
    """:func:`loop_transfer` at every frequency of ``w_rad_s`` at once."""
    s = 1j * w_rad_s
    controller = kp + ki / s + kd * s / (1.0 + timing.rate_filter_s * s)
    axis = 1.0 / (plant.inertia * s * s + plant.damping * s + plant.stiffness)
    lag = 1.0 / (1.0 + plant.lag_s * s)
    return np.asarray(controller * axis * lag * np.exp(-s * timing.dead_time_s),
                      dtype=np.complex128)


def loop_margins(plant: AxisPlant, timing: LoopTiming, kp: float, ki: float,
                 kd: float) -> Margins:
    """Gain, gain-reduction and phase margins of the loop, from a sweep up to Nyquist.

    Where the unwrapped phase crosses −180° with |L| < 1 the loop tolerates 1/|L| more gain;
    where it crosses with |L| > 1 (a PID's low end) it tolerates |L| less. The phase margin is
    180° + the phase where |L| falls through 1 (the last such crossing).
    """
    w_lo = 1e-3
    w_hi = math.pi / timing.control_period_s
    ratio = (w_hi / w_lo) ** (1.0 / (_SWEEP_POINTS - 1))
    w = w_lo * ratio ** np.arange(_SWEEP_POINTS, dtype=np.float64)
    values = _loop_transfer(plant, timing, kp, ki, kd, w)
    mag, angle = np.abs(values), np.angle(values)
    # unwrapped phase: the first point in (-2π, 0], then each step taken as the shortest turn
    first = angle[0] if angle[0] <= 0.0 else angle[0] - 2.0 * math.pi
    turn = np.diff(angle)
    turn -= 2.0 * math.pi * np.rint(turn / (2.0 * math.pi))
    unwrapped = np.cumsum(np.concatenate(([first], turn)))
    u0, u1, m0, m1 = unwrapped[:-1], unwrapped[1:], mag[:-1], mag[1:]

    gain_up = gain_down = math.inf
    crossing = ((u0 + math.pi) * (u1 + math.pi) <= 0.0) & (u0 != u1)
    for i in np.flatnonzero(crossing).tolist():
        at = _interpolate(float(u0[i]), float(u1[i]), float(m0[i]), float(m1[i]), -math.pi)
        if at < 1.0:
            gain_up = min(gain_up, -20.0 * math.log10(at))
        else:
            gain_down = min(gain_down, 20.0 * math.log10(at))
    phase_margin, crossover = 180.0, 0.0
    falls = np.flatnonzero((m0 >= 1.0) & (m1 < 1.0))
    if falls.size:
        i = int(falls[-1])  # the last fall through |L| = 1
        phase_at = _interpolate(float(m0[i]), float(m1[i]), float(u0[i]), float(u1[i]), 1.0)
        phase_margin = math.degrees(phase_at) + 180.0
        crossover = math.sqrt(float(w[i]) * float(w[i + 1]))
    return Margins(gain_up, gain_down, phase_margin, crossover)


def _interpolate(x0: float, x1: float, y0: float, y1: float, x: float) -> float:
    """y at x on the line through (x0, y0), (x1, y1) (x0 != x1)."""
    if x1 == x0:
        return y0
    return y0 + (y1 - y0) * (x - x0) / (x1 - x0)


def gains_for_crossover(plant: AxisPlant, crossover_rad_s: float) -> PidDesign:
    """The design rule's gains for a crossover ``ω_c`` (see the module docstring)."""
    kd = plant.inertia * crossover_rad_s
    kp = kd * crossover_rad_s / P_ZERO_RATIO
    ki = kp * crossover_rad_s / I_ZERO_RATIO
    return PidDesign(kp, ki, kd, crossover_rad_s)


def design_axis(plant: AxisPlant, timing: LoopTiming, *, gain_margin_db: float = GAIN_MARGIN_DB,
                phase_margin_deg: float = PHASE_MARGIN_DEG,
                gain_reduction_db: float = GAIN_REDUCTION_DB) -> PidDesign:
    """The fastest design-rule gains whose nominal loop keeps the given margins.

    Raises :class:`AssistError` when no crossover from 0.05 rad/s up meets them (a dead time
    too long for any useful loop).
    """
    best: PidDesign | None = None
    w = 0.05
    while w < math.pi / timing.control_period_s:
        candidate = gains_for_crossover(plant, w)
        m = loop_margins(plant, timing, candidate.kp, candidate.ki, candidate.kd)
        if m.meets(gain_margin_db, phase_margin_deg, gain_reduction_db):
            best = candidate
        elif best is not None:
            break
        w *= 1.05
    if best is None:
        raise AssistError(f"no loop meets {gain_margin_db} dB / {phase_margin_deg}° with a dead "
                          f"time of {timing.dead_time_s:.3f} s")
    return best


#: The vehicle the default gains (:class:`~service.assist.gains.AssistGains`) are designed
#: for: the standard BlueROV2 of ``config/bluerov2.yaml``'s ``dynamics`` (von Benzon et al.
#: 2022, Table A1). A vehicle file without ``dynamics`` is taken to be this vehicle.
REFERENCE_DYNAMICS = VehicleDynamics(
    mass_kg=13.5, inertia_kg_m2=(0.26, 0.23, 0.37),
    added_mass=(6.36, 7.12, 18.68, 0.189, 0.135, 0.222), thruster_time_constant_s=0.05)

#: The sensing the defaults are designed at: ATTITUDE at 50 Hz, depth at 25 Hz (what the
#: daemon asks the autopilot for, TELEMETRY_INTERVALS_US), 5 ms of link latency, the daemon's
#: 50 Hz output, the depth rate through the tracker's 40 ms filter.
ATTITUDE_TIMING = LoopTiming(sample_period_s=0.02, latency_s=0.005, control_period_s=0.02)
DEPTH_TIMING = LoopTiming(sample_period_s=0.04, latency_s=0.005, control_period_s=0.02,
                          rate_filter_s=0.04)

#: The same with the autopilot's own depth rate (GLOBAL_POSITION_INT vz, its EKF's vertical
#: speed): no filter of ours on the derivative, so the loop may be faster with the same margins.
DEPTH_TIMING_MEASURED_RATE = dataclasses.replace(DEPTH_TIMING, rate_filter_s=0.0)

AXES = ("depth", "roll", "pitch", "yaw")


@functools.cache
def measured_rate_boost() -> float:
    """The depth loop's crossover with the autopilot's vz over the one with the tracker's rate,
    both by the design rule on the reference vehicle at the nominal margins (about 1.4): the
    factor by which the depth loop is scheduled up while vz leads (kd × r, kp × r², ki × r³)."""
    plant = axis_plants(REFERENCE_DYNAMICS)[0]
    return (design_axis(plant, DEPTH_TIMING_MEASURED_RATE).crossover_rad_s
            / design_axis(plant, DEPTH_TIMING).crossover_rad_s)


def axis_inertias(dynamics: VehicleDynamics) -> tuple[float, float, float, float]:
    """Rigid plus added inertia of depth (kg), roll, pitch and yaw (kg·m²)."""
    i_x, i_y, i_z = dynamics.inertia_kg_m2
    a = dynamics.added_mass
    return (dynamics.mass_kg + a[2], i_x + a[3], i_y + a[4], i_z + a[5])


def axis_plants(dynamics: VehicleDynamics) -> tuple[AxisPlant, ...]:
    """The four axes as the design sees them: inertia and thrust lag only (no damping or
    restoring moment is counted on)."""
    lag = dynamics.thruster_time_constant_s
    return tuple(AxisPlant(j, lag_s=lag) for j in axis_inertias(dynamics))


def reference_design() -> dict[str, PidDesign]:
    """The design rule applied to :data:`REFERENCE_DYNAMICS` at the nominal sensing."""
    plants = axis_plants(REFERENCE_DYNAMICS)
    timings = (DEPTH_TIMING, ATTITUDE_TIMING, ATTITUDE_TIMING, ATTITUDE_TIMING)
    return {name: design_axis(p, t) for name, p, t in zip(AXES, plants, timings, strict=True)}


def gain_scales(dynamics: VehicleDynamics | None) -> tuple[float, float, float, float]:
    """Per axis (depth, roll, pitch, yaw) the factor by which gains designed for the reference
    vehicle are multiplied for ``dynamics`` (None: the reference itself), so that the closed
    loop stays the same: every gain of the design rule is the axis's inertia times a rate."""
    if dynamics is None:
        return (1.0, 1.0, 1.0, 1.0)
    own, ref = axis_inertias(dynamics), axis_inertias(REFERENCE_DYNAMICS)
    return (own[0] / ref[0], own[1] / ref[1], own[2] / ref[2], own[3] / ref[3])


def sensing_ratio(nominal: LoopTiming, sample_period_s: float | None) -> float:
    """How much slower than designed the loop must be when its measurement comes every
    ``sample_period_s`` instead of the nominal period: the nominal dead time (with the rate
    filter) over the one at that period, at most 1 (None: not known yet, 1).

    With the design rule's fixed ratios the margins of an inertia with a dead time depend on
    ω_c·τ alone, so the crossover is scaled by this ratio r: kd by r, kp by r², ki by r³
    (:meth:`~service.assist.gains.AxisGains.scheduled`). The thrusters' lag is left out of τ on
    purpose: a vehicle without it (ArduSub SITL's) would otherwise keep too much gain at a slow
    rate. ATTITUDE at 10 Hz instead of 50 gives r = 0.43, depth at 5 Hz instead of 25 gives 0.50;
    the margins stay at least those of the nominal design (``docs/assist.md`` §2).
    """
    if sample_period_s is None or not sample_period_s > nominal.sample_period_s:
        return 1.0
    tau_s = nominal.dead_time_s + nominal.rate_filter_s  # a sample is held half a period
    return tau_s / (tau_s + 0.5 * (sample_period_s - nominal.sample_period_s))
