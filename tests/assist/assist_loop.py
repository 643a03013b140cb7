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

The plant can be another than the vehicle the allocator and the assists are built for (always
``config/sim_bluerov2.yaml``'s vehicle, ``config/bluerov2.yaml``, as the daemon's): ``plant=`` a
``simulator.PlantSection`` varies the buoyant BlueROV2, a ``SimConfig`` replaces it (e.g.
:func:`sitl_config`, ArduPilot SITL's submarine); ``sensors=`` a :class:`Sensors` sets the
rates, latency, noise and the depth message (``DepthFeed.EKF``: GLOBAL_POSITION_INT).
Also imported by ``bench/assist_response.py`` and ``bench/assist_family.py`` (as
``tests.assist.assist_loop``).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from allocator import Allocation, Allocator, Feasibility, Vehicle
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
from simulator import PlantSection, SimConfig, Simulation, load_sim_config

ROOT = Path(__file__).resolve().parents[2]
SIM_FILE = ROOT / "config" / "sim_bluerov2.yaml"
SITL_FILE = ROOT / "config" / "sim_sitl_vectored.yaml"
SITL_HEAVY_FILE = ROOT / "config" / "sim_sitl_vectored_6dof.yaml"
HEAVY_FILE = ROOT / "config" / "bluerov2_heavy.yaml"
SURFACE_HPA = 1013.25
BUOYANCY_N = 4.9  # the BlueROV2's net buoyancy in these runs (N, up)
START_DEPTH_M = 2.0


@functools.cache
def cached_sim_config(path: Path) -> SimConfig:
    """``load_sim_config(path)``, loaded once (the config is frozen: one serves every loop)."""
    return load_sim_config(path)


def buoyant_config(buoyancy_n: float = BUOYANCY_N, start_depth_m: float = START_DEPTH_M
                   ) -> SimConfig:
    """The sim file's vehicle with its volume set for ``buoyancy_n`` net upward force (N)."""
    cfg = cached_sim_config(SIM_FILE)
    body = cfg.body
    volume = (body.weight_n + buoyancy_n) / (body.rho_kg_m3 * body.g_m_s2)
    initial = dataclasses.replace(cfg.initial, position_ned_m=(0.0, 0.0, start_depth_m))
    return dataclasses.replace(cfg, body=dataclasses.replace(body, volume_m3=volume),
                               initial=initial)


def sitl_config() -> SimConfig:
    """ArduPilot SITL's submarine, ``config/sim_sitl_vectored.yaml`` (0.63 N buoyant, 2 m)."""
    return cached_sim_config(SITL_FILE)


def plant_config(plant: SimConfig | PlantSection | None = None, *,
                 buoyancy_n: float | None = None, start_depth_m: float | None = None
                 ) -> SimConfig:
    """The simulated vehicle: the buoyant BlueROV2 (:func:`buoyant_config`) varied by a
    ``PlantSection``, or a ``SimConfig`` as it is; ``buoyancy_n`` (N, up) and ``start_depth_m``
    replace its own when given (a PlantSection's ``buoyancy_n`` wins over both)."""
    if not isinstance(plant, SimConfig):
        config = buoyant_config(BUOYANCY_N if buoyancy_n is None else buoyancy_n,
                                START_DEPTH_M if start_depth_m is None else start_depth_m)
        return config if plant is None else config.with_plant(plant)
    config = plant
    if buoyancy_n is not None:
        config = config.with_plant(PlantSection(buoyancy_n=buoyancy_n))
    if start_depth_m is not None:
        initial = dataclasses.replace(config.initial, position_ned_m=(0.0, 0.0, start_depth_m))
        config = dataclasses.replace(config, initial=initial)
    return config


class DepthFeed(enum.Enum):
    """The autopilot message the depth reaches the assists by."""

    PRESSURE = "pressure"  # SCALED_PRESSURE2 press_abs, the external sensor (hPa)
    EKF = "ekf"  # GLOBAL_POSITION_INT relative_alt (mm, up) and vz (cm/s, down): the EKF's


@dataclass(frozen=True)
class Sensors:
    """What the assists hear of the vehicle, and when (the defaults: the daemon's requested
    rates on a Bar30, 10 ms of link latency)."""

    latency_s: float = 0.01  # every sample, from its measurement to the estimate
    attitude_hz: float = 50.0  # ATTITUDE (a whole fraction of the control rate)
    depth_hz: float = 25.0  # SCALED_PRESSURE2 or GLOBAL_POSITION_INT (likewise)
    attitude_noise_rad: float = 0.001  # Gaussian sigma on roll, pitch and yaw (AHRS)
    pressure_noise_hpa: float = 0.2  # Gaussian sigma on press_abs (Bar30: 0.2 mbar resolution)
    depth_noise_m: float = 0.0  # uniform within ± this on the depth measured (SITL's baro)
    depth_feed: DepthFeed = DepthFeed.PRESSURE

    def __post_init__(self) -> None:
        for name in ("attitude_hz", "depth_hz"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"sensors {name}: must be > 0, got {getattr(self, name)!r}")
        for name in ("latency_s", "attitude_noise_rad", "pressure_noise_hpa", "depth_noise_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"sensors {name}: must be finite and >= 0, got {value!r}")


#: SITL's depth: a barometer with uniform ±0.02 m noise (``SIM_BARO_RND`` in ArduSub's sub.parm)
#: and no pressure quantisation of its own, at the rates the daemon asks for.
SITL_SENSORS = Sensors(pressure_noise_hpa=0.0, depth_noise_m=0.02)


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
    """Simulation + sensors + assists + allocator; ``run`` flies with held raw sticks.

    ``plant``: the simulated vehicle (:func:`plant_config`: None, the buoyant BlueROV2; a
    ``PlantSection`` varying it; a ``SimConfig``), flown with the allocation and the assists of
    ``vehicle`` (default ``config/bluerov2.yaml``, through ``config/sim_bluerov2.yaml``), which
    must drive the plant's channels. ``sensors``: rates, latency, noise and depth message;
    ``attitude_hz``, ``depth_hz`` and ``latency_s`` replace its fields when given.
    ``pilot_gain``: the ``PilotMapper``'s gain (1: the whole stick authority, which the loops
    are tested against; ArduSub's default is 0.5).
    """

    def __init__(self, gains: AssistGains | None = None, *,
                 plant: SimConfig | PlantSection | None = None, sensors: Sensors | None = None,
                 vehicle: Vehicle | None = None, buoyancy_n: float | None = None,
                 start_depth_m: float | None = None, control_hz: float = 50.0,
                 attitude_hz: float | None = None, depth_hz: float | None = None,
                 latency_s: float | None = None, seed: int = 1, priority: bool = True,
                 pilot_gain: float = 1.0) -> None:
        self.config = plant_config(plant, buoyancy_n=buoyancy_n, start_depth_m=start_depth_m)
        self.sim = Simulation(self.config)
        self.vehicle = cached_sim_config(SIM_FILE).vehicle if vehicle is None else vehicle
        sensors = sensors or Sensors()
        self.sensors = dataclasses.replace(
            sensors, attitude_hz=sensors.attitude_hz if attitude_hz is None else attitude_hz,
            depth_hz=sensors.depth_hz if depth_hz is None else depth_hz,
            latency_s=sensors.latency_s if latency_s is None else latency_s)
        self._channels = tuple(t.channel for t in self.vehicle.thrusters)
        if sorted(self._channels) != sorted(self.sim.thrusters.channels):
            raise ValueError(f"vehicle {self.vehicle.name!r} drives channels {self._channels}, "
                             f"the plant has {self.sim.thrusters.channels}")
        # The daemon's default policy (one scale for the whole wrench): the assist's corrections
        # are allocated first and only the pilot's demand is scaled, so a saturated horizontal
        # subsystem cannot take the depth loop's authority.
        self.allocator = Allocator(self.vehicle, Feasibility.EXACT, compensate_coupling=True)
        self.owners = subsystem_of_dof(self.vehicle)
        self.yaw_row = tuple(float(n) for n in self.vehicle.B[5])
        self.priority = priority
        self.mapper = PilotMapper(PilotConfig(gain=GainConfig(default=pilot_gain)))
        self.estimate = VehicleEstimate(SensingConfig())
        self.assist = AssistController.for_vehicle(self.vehicle, gains)
        self.feedback: SaturationFeedback = NO_SATURATION
        self.trace = Trace()
        self.steps_per_cycle = round(self.config.timing.physics_rate_hz / control_hz)
        self.period_s = self.steps_per_cycle * self.sim.dt_s
        self.attitude_every = _every(control_hz, self.sensors.attitude_hz, "attitude_hz")
        self.depth_every = _every(control_hz, self.sensors.depth_hz, "depth_hz")
        self.latency_s = self.sensors.latency_s
        body, sensing = self.config.body, self.estimate.config
        # depth as the autopilot reports it: its pressure converted with the estimate's density
        self._reported_depth_per_m = (body.rho_kg_m3 * body.g_m_s2) / (
            sensing.water_density_kg_m3 * sensing.g_m_s2)
        self._cycle = 0
        self._in_flight: deque[tuple[float, str, tuple[float, ...]]] = deque()
        self._rng = np.random.default_rng(seed)
        self.sensors_on = {"attitude": True, "depth": True}
        #: Hook for the EKF's vertical speed: with ``DepthFeed.EKF`` each GLOBAL_POSITION_INT
        #: (whose vz the estimate takes with relative_alt) also calls this with (reception
        #: time s, vz m/s down).
        self.on_climb_rate: Callable[[float, float], object] | None = None

    # -- sensors ---------------------------------------------------------------------------
    def _sample(self, now_s: float) -> None:
        eta, nu = self.sim.eta, self.sim.nu
        sensors = self.sensors
        if self.sensors_on["attitude"] and self._cycle % self.attitude_every == 0:
            noise = self._rng.normal(0.0, sensors.attitude_noise_rad, 3)
            values = (*(eta[3:6] + noise), *nu[3:6])
            yaw = math.remainder(values[2], 2.0 * math.pi)
            self._in_flight.append((now_s + self.latency_s, "attitude",
                                    (values[0], values[1], yaw, *values[3:])))
        if self.sensors_on["depth"] and self._cycle % self.depth_every == 0:
            depth = float(eta[2])
            if sensors.depth_noise_m > 0.0:
                depth += float(self._rng.uniform(-sensors.depth_noise_m, sensors.depth_noise_m))
            if sensors.depth_feed is DepthFeed.PRESSURE:
                body = self.config.body
                press = SURFACE_HPA + body.rho_kg_m3 * body.g_m_s2 * depth / 100.0
                press += float(self._rng.normal(0.0, sensors.pressure_noise_hpa))
                self._in_flight.append((now_s + self.latency_s, "pressure", (press,)))
            else:  # GLOBAL_POSITION_INT: relative_alt mm up, vz cm/s down, as integers
                relative_alt_mm = float(round(-depth * self._reported_depth_per_m * 1000.0))
                vz_m_s = round(float(self.sim.ned_velocity_m_s()[2]) * 100.0) / 100.0
                self._in_flight.append((now_s + self.latency_s, "ekf", (relative_alt_mm,
                                                                        vz_m_s)))
        while self._in_flight and self._in_flight[0][0] <= now_s + 1e-9:
            t, kind, values = self._in_flight.popleft()
            if kind == "attitude":
                self.estimate.feed_attitude(t, *values)
            elif kind == "pressure":
                self.estimate.feed_pressure(t, values[0])
            else:
                self.estimate.feed_relative_alt(t, values[0], values[1] * 100.0)
                if self.on_climb_rate is not None:
                    self.on_climb_rate(t, values[1])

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
            self.feedback = SaturationFeedback.from_priority_allocation(alloc, part, self.owners,
                                                                       self.yaw_row)
        else:
            alloc = self.allocator.allocate([p + c for p, c in
                                             zip(pilot, out.tau_correction, strict=True)])
            self.feedback = SaturationFeedback.from_allocation(alloc, self.yaw_row)
        for channel, pwm in zip(self._channels, alloc.pwm_list(), strict=True):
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


def _every(control_hz: float, rate_hz: float, name: str) -> int:
    """Control cycles per sample of a sensor at ``rate_hz``."""
    every = round(control_hz / rate_hz)
    if every < 1 or abs(every * rate_hz - control_hz) > 1e-6 * control_hz:
        raise ValueError(f"sensors {name}: {rate_hz:g} Hz must be the control rate "
                         f"({control_hz:g} Hz) divided by a whole number")
    return every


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
