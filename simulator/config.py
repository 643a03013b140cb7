"""Simulation config: hydrodynamics, timing, thruster lag and start pose, validated at load.

The file (e.g. ``config/sim_bluerov2.yaml``) names the vehicle geometry file; geometry, thruster
limits, channels and the T200 curve come from there through :func:`allocator.load_vehicle`,
so the simulator drives exactly the vehicle the daemon allocates for. Its sections are declared
in :mod:`simulator.sim_file` (types, defaults, bounds, descriptions; reference in
``docs/sim-config-reference.md``); every error names the file, the key path and the value.

Schema (every key is required unless a default is given; unknown keys are errors)::

    vehicle: bluerov2.yaml          # path, relative to this file
    body:
      mass_kg, volume_m3, rho_kg_m3, g_m_s2
      r_g_b_m: [x, y, z]            # CG in body axes from the geometry origin
      r_b_b_m: [x, y, z]            # CB
      inertia_cg_kg_m2: [Ix, Iy, Iz]
      added_mass: [6]               # magnitudes, DOF order X Y Z K M N
      damping_linear: [6]
      damping_quadratic: [6]
    thrusters:
      time_constant_s: 0.05
      supply_voltage_v: null        # null: the vehicle file's supply voltage
    plant:                          # optional: the body and thrusters varied (all 1: as given)
      mass_scale, added_mass_scale, inertia_scale, damping_scale, thrust_scale: 1.0
      thrust_scale_by_thruster: null  # one more multiplier per thruster
      buoyancy_n: null              # net buoyancy (N, up): the volume is set for it
      thrust_time_constant_s: null  # replaces thrusters.time_constant_s
    battery:                        # optional: a falling supply voltage (simulator/battery.py)
      start_v, end_v, drain_s
    timing:                         # all optional
      physics_rate_hz: 200
      telemetry_rate_hz: 25
      override_timeout_s: 1.0       # PX4 flavour's command timeout (ArduSub: RC_OVERRIDE_TIME)
      status_interval_s: 5.0
    initial:                        # optional
      position_ned_m: [0, 0, 0]
      attitude_deg: [0, 0, 0]       # roll, pitch, yaw
    autopilot:                      # optional, the ArduSub flavour's autopilot
      params: {MAV_GCS_SYSID: 1}    # parameter values at start (names: simulator.ardusub)
      rc_receiver: none             # none | neutral | no_pulse
      script: false                 # rovalloc.lua is in the scripts folder at start
      ftp_root: null                # directory MAVLink FTP serves, relative to this file;
                                    # null: an in-memory file system
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from allocator import AllocatorError, Vehicle, load_vehicle
from allocator.declare import BASE_DIR, config_problem
from allocator.errors import NO_VALUE
from allocator.yaml_loading import ConfigFileError, load_yaml_file
from simulator.base.errors import SimConfigError
from simulator.battery import BatterySchedule, battery_schedule
from simulator.dynamics import BodyParameters
from simulator.sim_file import (
    SIM_FILE,
    AutopilotConfig,
    InitialState,
    PlantSection,
    SimFile,
    ThrusterModelConfig,
    TimingConfig,
    known_param_names,
)

__all__ = [
    "AutopilotConfig",
    "InitialState",
    "PlantSection",
    "SimConfig",
    "ThrusterModelConfig",
    "TimingConfig",
    "check_rates",
    "known_param_names",
    "load_sim_config",
    "parse_sim_config",
]


@dataclass(frozen=True)
class SimConfig:
    """Everything one simulation run needs; ``source`` is the file it came from.

    ``body`` and ``thrusters`` are what the simulation runs with: the file's, varied by its
    ``plant:`` section; ``plant`` is that variation (its thrust scales apply in
    :class:`simulator.thrusters.ThrusterBank`).
    """

    source: str
    vehicle: Vehicle
    body: BodyParameters
    thrusters: ThrusterModelConfig
    timing: TimingConfig
    initial: InitialState
    autopilot: AutopilotConfig = field(default_factory=AutopilotConfig)
    battery: BatterySchedule | None = None  # None: constant at supply_voltage_v
    plant: PlantSection = field(default_factory=PlantSection)

    @property
    def supply_voltage_v(self) -> float:
        """The voltage the thrust curve is read at when no battery schedule is given (V)."""
        v = self.thrusters.supply_voltage_v
        return self.vehicle.supply_voltage_v if v is None else v

    @property
    def battery_schedule(self) -> BatterySchedule:
        """The supply voltage over the run."""
        return self.battery or BatterySchedule.constant(self.supply_voltage_v)

    @property
    def thrust_scales(self) -> tuple[float, ...]:
        """Each thruster's thrust multiplier (the plant variation's)."""
        return self.plant.thrust_scales(self.vehicle.n_thrusters)

    def with_plant(self, plant: PlantSection) -> SimConfig:
        """This plant varied further by ``plant`` (scales multiply, see `PlantSection.then`).

        Raises:
            SimConfigError: naming ``plant.<key>`` of this config's source (a negative volume,
                not one thrust scale per thruster).
        """
        body, thrusters = _varied(self.source, self.body, self.thrusters, plant,
                                  self.vehicle.n_thrusters)
        return dataclasses.replace(self, body=body, thrusters=thrusters,
                                   plant=self.plant.then(plant))


def _varied(path: str, body: BodyParameters, thrusters: ThrusterModelConfig,
            plant: PlantSection, n_thrusters: int) -> tuple[BodyParameters, ThrusterModelConfig]:
    """The body and thruster model ``plant`` makes of these; errors name ``plant.<key>``."""
    try:
        varied = plant.vary_body(body)
    except ValueError as exc:
        key, value = ("buoyancy_n", plant.buoyancy_n) if plant.buoyancy_n is not None else (
            "mass_scale", plant.mass_scale)
        raise SimConfigError(path, f"plant.{key}", value, str(exc)) from exc
    try:
        plant.thrust_scales(n_thrusters)
    except ValueError as exc:
        raise SimConfigError(path, "plant.thrust_scale_by_thruster", plant.thrust_scale_by_thruster,
                             str(exc)) from exc
    if plant.thrust_time_constant_s is not None:
        thrusters = dataclasses.replace(thrusters,
                                        time_constant_s=plant.thrust_time_constant_s)
    return varied, thrusters


def _load_vehicle(raw: dict[Any, Any], path: str) -> Vehicle:
    vehicle_ref = raw.get("vehicle")
    if not isinstance(vehicle_ref, str) or not vehicle_ref:
        raise SimConfigError(path, "vehicle", vehicle_ref, "must name the vehicle geometry file")
    try:
        return load_vehicle(Path(path).parent / vehicle_ref)
    except AllocatorError as exc:
        raise SimConfigError(path, "vehicle", vehicle_ref, f"cannot load it ({exc})") from exc
    except OSError as exc:
        raise SimConfigError(path, "vehicle", vehicle_ref, f"cannot read it ({exc})") from exc


def parse_sim_config(raw: object, path: str, vehicle: Vehicle | None = None) -> SimConfig:
    """Validate a parsed YAML document; ``vehicle`` overrides the file's ``vehicle:`` key."""
    if not isinstance(raw, dict):
        raise SimConfigError(path, "<top>", raw, "must be a mapping")
    if vehicle is None:
        vehicle = _load_vehicle(raw, path)
    elif "vehicle" not in raw:
        raw = {**raw, "vehicle": vehicle.source}
    try:
        parsed = SIM_FILE.validate_python(raw, context={BASE_DIR: Path(path).parent})
    except ValidationError as exc:
        problem = config_problem(exc, SimFile, indexed=True)
        raise SimConfigError(path, problem.key, problem.value, problem.reason) from exc
    body = parsed.body.parameters()
    for i in range(6):
        if body.damping_linear[i] == 0.0 and body.damping_quadratic[i] == 0.0:
            raise SimConfigError(
                path, f"body.damping_linear[{i}]",
                0.0, "each DOF needs some linear or quadratic damping",
            )
    check_rates(parsed.timing, path, "timing.telemetry_rate_hz")
    if abs(parsed.initial.attitude_deg[1]) >= 80.0:
        raise SimConfigError(path, "initial.attitude_deg[1]",
                             parsed.initial.attitude_deg[1],
                             "pitch must be within ±80° (Euler angles are singular at ±90°)")
    default_v = vehicle.supply_voltage_v if parsed.thrusters.supply_voltage_v is None else (
        parsed.thrusters.supply_voltage_v)
    battery = battery_schedule(parsed.battery, path, default_v,
                               vehicle.curve_table.voltage_range_v)
    body, thrusters = _varied(path, body, parsed.thrusters, parsed.plant, vehicle.n_thrusters)
    return SimConfig(path, vehicle, body, thrusters, parsed.timing, parsed.initial,
                     parsed.autopilot, battery, parsed.plant)


def check_rates(timing: TimingConfig, path: str, key: str) -> None:
    """The telemetry period must be a whole number of integration steps."""
    ratio = timing.physics_rate_hz / timing.telemetry_rate_hz
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
        raise SimConfigError(
            path, key,
            timing.telemetry_rate_hz,
            f"must divide physics_rate_hz ({timing.physics_rate_hz:g}) a whole number of times",
        )


def load_sim_config(path: str | Path) -> SimConfig:
    """Load and validate a simulation config file.

    Raises:
        SimConfigError: naming the file, the key path and the offending value (also for an
            unreadable file, bad YAML, or a vehicle file the allocator rejects).
    """
    name = str(path)
    try:
        raw = load_yaml_file(path)
    except ConfigFileError as exc:  # too large, not UTF-8, aliases, too deep, not YAML
        raise SimConfigError(name, exc.where, NO_VALUE, exc.reason) from exc
    return parse_sim_config(raw, name)
