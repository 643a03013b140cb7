"""Closed loop in one process: simulator physics, sensors at ArduSub rates, assists, allocator.

Per control cycle (50 Hz, like the daemon's output loop): the sensors due are sampled from the
simulation (ATTITUDE at 50 Hz, SCALED_PRESSURE2 at 25 Hz: what the daemon asks ArduSub for with
MAV_CMD_SET_MESSAGE_INTERVAL; seeded noise of a Bar30's resolution; delivered after a link
latency), the pilot's raw MANUAL_CONTROL axes go through the daemon's own ``PilotMapper``, the
assist correction is added, the real ``allocator.Allocator`` (exact stage 1, coupling
compensation, as ``config/daemon.yaml``) allocates, and the PWMs drive the simulation for the
cycle. No network: the same code paths as the daemon without the sockets.

The vehicle is ``config/sim_bluerov2.yaml`` made positively buoyant (the sim file's volume is
slightly heavy): the BlueROV2 floats, so depth hold has a steady load to integrate away.
Also imported by ``bench/assist_response.py`` (as ``tests.assist.assist_loop``).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from allocator import Allocation, Allocator, Feasibility
from service.assist import (
    NO_SATURATION,
    AssistController,
    AssistGains,
    AssistMode,
    AssistOutput,
    ModeChange,
    PilotSticks,
    SaturationFeedback,
    SensingConfig,
    VehicleEstimate,
    split_for_allocation,
    subsystem_of_dof,
)
from service.config.daemon_config import PilotConfig
from service.config.pilot_controls import GainConfig
from service.pilot.mapping import PilotMapper
from simulator import SimConfig, Simulation, load_sim_config

ROOT = Path(__file__).resolve().parents[2]
SIM_FILE = ROOT / "config" / "sim_bluerov2.yaml"
SURFACE_HPA = 1013.25


def buoyant_config(buoyancy_n: float = 4.9, start_depth_m: float = 2.0) -> SimConfig:
    """The sim file's vehicle with its volume set for ``buoyancy_n`` net upward force (N)."""
    cfg = load_sim_config(SIM_FILE)
    body = cfg.body
    volume = (body.weight_n + buoyancy_n) / (body.rho_kg_m3 * body.g_m_s2)
    initial = dataclasses.replace(cfg.initial, position_ned_m=(0.0, 0.0, start_depth_m))
    return dataclasses.replace(cfg, body=dataclasses.replace(body, volume_m3=volume),
                               initial=initial)


@dataclass
class Trace:
    """One row per control cycle."""

    time_s: list[float] = field(default_factory=list)
    depth_m: list[float] = field(default_factory=list)
    roll_rad: list[float] = field(default_factory=list)
    pitch_rad: list[float] = field(default_factory=list)
    yaw_rad: list[float] = field(default_factory=list)
    yaw_rate_rad_s: list[float] = field(default_factory=list)
    outputs: list[AssistOutput] = field(default_factory=list)
    allocations: list[Allocation] = field(default_factory=list)

    def array(self, name: str) -> np.ndarray:
        """A column as an array."""
        return np.asarray(getattr(self, name), dtype=float)


class ClosedLoop:
    """Simulation + sensors + assists + allocator; ``run`` flies with held raw sticks."""

    def __init__(self, gains: AssistGains | None = None, *, buoyancy_n: float = 4.9,
                 start_depth_m: float = 2.0, control_hz: float = 50.0,
                 attitude_hz: float = 50.0, depth_hz: float = 25.0,
                 latency_s: float = 0.01, seed: int = 1, priority: bool = True) -> None:
        self.config = buoyant_config(buoyancy_n, start_depth_m)
        self.sim = Simulation(self.config)
        vehicle = self.config.vehicle
        # The daemon's default policy (one scale for the whole wrench): the assist's corrections
        # are allocated first and only the pilot's demand is scaled, so a saturated horizontal
        # subsystem cannot take the depth loop's authority.
        self.allocator = Allocator(vehicle, Feasibility.EXACT, compensate_coupling=True)
        self.owners = subsystem_of_dof(vehicle)
        self.priority = priority
        # full gain: the loops are tested against the whole stick authority (saturation)
        self.mapper = PilotMapper(PilotConfig(gain=GainConfig(default=1.0)))
        self.estimate = VehicleEstimate(SensingConfig())
        self.assist = AssistController.for_vehicle(vehicle, gains)
        self.feedback: SaturationFeedback = NO_SATURATION
        self.trace = Trace()
        self.steps_per_cycle = round(self.config.timing.physics_rate_hz / control_hz)
        self.period_s = self.steps_per_cycle * self.sim.dt_s
        self.attitude_every = round(control_hz / attitude_hz)
        self.depth_every = round(control_hz / depth_hz)
        self.latency_s = latency_s
        self._cycle = 0
        self._in_flight: deque[tuple[float, str, tuple[float, ...]]] = deque()
        self._rng = np.random.default_rng(seed)
        self.sensors_on = {"attitude": True, "depth": True}

    # -- sensors ---------------------------------------------------------------------------
    def _sample(self, now_s: float) -> None:
        eta, nu = self.sim.eta, self.sim.nu
        if self.sensors_on["attitude"] and self._cycle % self.attitude_every == 0:
            noise = self._rng.normal(0.0, 0.001, 3)  # AHRS attitude noise, rad
            values = (*(eta[3:6] + noise), *nu[3:6])
            yaw = math.remainder(values[2], 2.0 * math.pi)
            self._in_flight.append((now_s + self.latency_s, "attitude",
                                    (values[0], values[1], yaw, *values[3:])))
        if self.sensors_on["depth"] and self._cycle % self.depth_every == 0:
            body = self.config.body
            press = SURFACE_HPA + body.rho_kg_m3 * body.g_m_s2 * float(eta[2]) / 100.0
            press += float(self._rng.normal(0.0, 0.2))  # Bar30: 0.2 mbar resolution
            self._in_flight.append((now_s + self.latency_s, "pressure", (press,)))
        while self._in_flight and self._in_flight[0][0] <= now_s + 1e-9:
            t, kind, values = self._in_flight.popleft()
            if kind == "attitude":
                self.estimate.feed_attitude(t, *values)
            else:
                self.estimate.feed_pressure(t, values[0])

    # -- flying ----------------------------------------------------------------------------
    def request(self, mode: AssistMode) -> ModeChange:
        """Ask the assists for ``mode`` now."""
        change, _ = self.assist.request_mode(mode, self.estimate.snapshot(self.sim.time_s))
        return change

    def cycle(self, x: int = 0, y: int = 0, z: int = 500, r: int = 0) -> AssistOutput:
        """One control cycle with raw MANUAL_CONTROL axes (z 0..1000, 500 neutral)."""
        now = self.sim.time_s
        self._sample(now)
        sticks = PilotSticks.from_manual_control(x, y, z, r)
        pilot = self.mapper.wrench_values(x, y, z, r)
        out = self.assist.update(now, sticks, pilot, self.estimate.snapshot(now), self.feedback)
        if self.priority:
            part, prio = split_for_allocation(out.mode, pilot, out.tau_correction)
            alloc = self.allocator.allocate_priority(part, prio)
            self.feedback = SaturationFeedback.from_priority_allocation(alloc, part, self.owners)
        else:
            alloc = self.allocator.allocate([p + c for p, c in
                                             zip(pilot, out.tau_correction, strict=True)])
            self.feedback = SaturationFeedback.from_allocation(alloc)
        for channel, pwm in zip(self.sim.thrusters.channels, alloc.pwm_list(), strict=True):
            self.sim.commands.set(channel, float(pwm), now)
        self.sim.advance(self.steps_per_cycle)
        self._cycle += 1
        eta, nu = self.sim.eta, self.sim.nu
        tr = self.trace
        tr.time_s.append(self.sim.time_s)
        tr.depth_m.append(float(eta[2]))
        tr.roll_rad.append(float(eta[3]))
        tr.pitch_rad.append(float(eta[4]))
        tr.yaw_rad.append(float(eta[5]))
        tr.yaw_rate_rad_s.append(float(nu[5]))
        tr.outputs.append(out)
        tr.allocations.append(alloc)
        return out

    def run(self, seconds: float, **sticks: int) -> slice:
        """Fly ``seconds`` with the given raw sticks held; the slice of the trace it made."""
        start = len(self.trace.time_s)
        for _ in range(round(seconds / self.period_s)):
            self.cycle(**sticks)
        return slice(start, len(self.trace.time_s))

    def settle(self, seconds: float = 5.0) -> None:
        """Fly hands-off (for the estimate and the integrators to settle)."""
        self.run(seconds)


def heading_unwrapped(trace: Trace) -> np.ndarray:
    """Yaw (rad) without the ±pi jumps."""
    return np.unwrap(trace.array("yaw_rad"))


@dataclass(frozen=True)
class StepMetrics:
    """Figures of a step response (m, s)."""

    rise_s: float  # 10 % to 90 % of the step
    settle_s: float  # from the step until the error stays within the band
    overshoot_m: float
    steady_error_m: float  # mean |error| over the last second


def step_metrics(time_s: np.ndarray, value: np.ndarray, start: float, target: float,
                 t0_s: float, band_m: float) -> StepMetrics:
    """Metrics of ``value`` going from ``start`` to ``target`` after ``t0_s``."""
    after = time_s >= t0_s
    t, v = time_s[after] - t0_s, value[after]
    step = target - start
    frac = (v - start) / step
    rise = float(t[np.argmax(frac >= 0.9)] - t[np.argmax(frac >= 0.1)])
    outside = np.nonzero(np.abs(v - target) > band_m)[0]
    settle = 0.0 if outside.size == 0 else float(t[min(outside[-1] + 1, t.size - 1)])
    overshoot = float(max(0.0, np.max((v - target) * np.sign(step))))
    steady = float(np.mean(np.abs(v[t >= t[-1] - 1.0] - target)))
    return StepMetrics(rise, settle, overshoot, steady)
