"""Simulation config: hydrodynamics, timing, thruster lag and start pose, validated at load.

The file (e.g. ``config/sim_bluerov2.yaml``) names the vehicle geometry file; geometry, thruster
limits, channels and the T200 curve come from there through :func:`allocator.load_vehicle`,
so the simulator drives exactly the vehicle the daemon allocates for.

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

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from allocator import AllocatorError, Vehicle, load_vehicle
from allocator.errors import NO_VALUE
from allocator.yaml_loading import ConfigFileError, load_yaml_file
from simulator.ardusub.params import IdNames, ardusub_param_specs
from simulator.ardusub.rc_input import RcReceiver
from simulator.ardusub.script import script_param_specs
from simulator.battery import BatterySchedule, parse_battery
from simulator.dynamics import BodyParameters
from simulator.errors import SimConfigError

__all__ = [
    "AutopilotConfig",
    "InitialState",
    "SimConfig",
    "ThrusterModelConfig",
    "TimingConfig",
    "check_rates",
    "known_param_names",
    "load_sim_config",
    "parse_sim_config",
]


@dataclass(frozen=True)
class ThrusterModelConfig:
    """First-order thrust lag and the supply voltage the T200 curve is read at."""

    time_constant_s: float = 0.05
    supply_voltage_v: float | None = None


@dataclass(frozen=True)
class TimingConfig:
    """Integration and publication rates; the physics rate is a multiple of the telemetry rate."""

    physics_rate_hz: float = 200.0
    telemetry_rate_hz: float = 25.0
    override_timeout_s: float = 1.0
    status_interval_s: float = 5.0

    @property
    def steps_per_output(self) -> int:
        """RK4 steps per telemetry (output) period."""
        return round(self.physics_rate_hz / self.telemetry_rate_hz)

    @property
    def dt_s(self) -> float:
        """Integration step (s)."""
        return 1.0 / self.physics_rate_hz


@dataclass(frozen=True)
class InitialState:
    """Start pose: NED position (m) and roll, pitch, yaw (degrees)."""

    position_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class AutopilotConfig:
    """The simulated ArduSub's set-up: parameters, RC receiver, script, FTP file system."""

    params: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    rc_receiver: RcReceiver = RcReceiver.NONE
    script: bool = False
    ftp_root: Path | None = None


def known_param_names() -> frozenset[str]:
    """Every parameter name the ArduSub flavour declares (both id naming schemes)."""
    specs = [*ardusub_param_specs(), *ardusub_param_specs(ids=IdNames.legacy()),
             *script_param_specs()]
    return frozenset(spec.name for spec in specs)


@dataclass(frozen=True)
class SimConfig:
    """Everything one simulation run needs; ``source`` is the file it came from."""

    source: str
    vehicle: Vehicle
    body: BodyParameters
    thrusters: ThrusterModelConfig
    timing: TimingConfig
    initial: InitialState
    autopilot: AutopilotConfig = AutopilotConfig()
    battery: BatterySchedule | None = None  # None: constant at supply_voltage_v

    @property
    def supply_voltage_v(self) -> float:
        """The voltage the thrust curve is read at when no battery schedule is given (V)."""
        v = self.thrusters.supply_voltage_v
        return self.vehicle.supply_voltage_v if v is None else v

    @property
    def battery_schedule(self) -> BatterySchedule:
        """The supply voltage over the run."""
        return self.battery or BatterySchedule.constant(self.supply_voltage_v)


class _Reader:
    """Strict access to one mapping of the file; every error names file, key path and value."""

    def __init__(self, path: str, key: str, raw: object) -> None:
        if not isinstance(raw, Mapping):
            raise SimConfigError(path, key or "<top>", "must be a mapping", raw)
        self.path, self.key, self.raw = path, key, dict(raw)
        self._seen: set[str] = set()

    def _full(self, name: str) -> str:
        return f"{self.key}.{name}" if self.key else name

    def has(self, name: str) -> bool:
        return name in self.raw

    def child(self, name: str) -> _Reader:
        self._seen.add(name)
        return _Reader(self.path, self._full(name), self.raw.get(name, {}))

    def number(
        self, name: str, default: float | None = None, *, low: float | None = None,
        low_open: bool = False, allow_none: bool = False,
    ) -> float | None:
        self._seen.add(name)
        if name not in self.raw:
            if default is None and not allow_none:
                raise SimConfigError(self.path, self._full(name), "is required", None)
            return default
        value = self.raw[name]
        if value is None and allow_none:
            return None
        return self._check(self._full(name), value, low, low_open)

    def real(self, name: str, default: float | None = None, **kw: Any) -> float:
        value = self.number(name, default, **kw)
        assert value is not None  # number() raises when a required key is missing
        return value

    def vector(self, name: str, length: int, default: tuple[float, ...] | None = None,
               *, low: float | None = None) -> tuple[float, ...]:
        self._seen.add(name)
        if name not in self.raw:
            if default is None:
                raise SimConfigError(self.path, self._full(name), "is required", None)
            return default
        value = self.raw[name]
        if not isinstance(value, list | tuple) or len(value) != length:
            raise SimConfigError(
                self.path, self._full(name), f"must be a list of {length} numbers", value
            )
        return tuple(
            self._check(f"{self._full(name)}[{i}]", v, low, False) for i, v in enumerate(value)
        )

    def _check(self, key: str, value: object, low: float | None, low_open: bool) -> float:
        if (isinstance(value, bool) or not isinstance(value, int | float)
                or not math.isfinite(value)):
            raise SimConfigError(self.path, key, "must be a finite number", value)
        v = float(value)
        if low is not None and (v <= low if low_open else v < low):
            relation = ">" if low_open else ">="
            raise SimConfigError(self.path, key, f"must be {relation} {low:g}", value)
        return v

    def finish(self) -> None:
        unknown = sorted(set(self.raw) - self._seen, key=str)
        if unknown:
            raise SimConfigError(self.path, self._full(str(unknown[0])), "unknown key", unknown[0])


def _vec3(v: tuple[float, ...]) -> tuple[float, float, float]:
    return (v[0], v[1], v[2])


def _vec6(v: tuple[float, ...]) -> tuple[float, float, float, float, float, float]:
    return (v[0], v[1], v[2], v[3], v[4], v[5])


def parse_sim_config(raw: object, path: str, vehicle: Vehicle | None = None) -> SimConfig:
    """Validate a parsed YAML document; ``vehicle`` overrides the file's ``vehicle:`` key."""
    top = _Reader(path, "", raw)
    if vehicle is None:
        top._seen.add("vehicle")
        vehicle_ref = top.raw.get("vehicle")
        if not isinstance(vehicle_ref, str) or not vehicle_ref:
            raise SimConfigError(path, "vehicle", "must name the vehicle geometry file",
                                 vehicle_ref)
        vehicle_path = Path(path).parent / vehicle_ref
        try:
            vehicle = load_vehicle(vehicle_path)
        except AllocatorError as exc:
            raise SimConfigError(path, "vehicle", f"cannot load it ({exc})", vehicle_ref) from exc
        except OSError as exc:
            raise SimConfigError(path, "vehicle", f"cannot read it ({exc})", vehicle_ref) from exc
    elif "vehicle" in top.raw:
        top._seen.add("vehicle")

    b = top.child("body")
    body = BodyParameters(
        mass_kg=b.real("mass_kg", low=0.0, low_open=True),
        volume_m3=b.real("volume_m3", low=0.0),
        rho_kg_m3=b.real("rho_kg_m3", low=0.0, low_open=True),
        g_m_s2=b.real("g_m_s2", low=0.0, low_open=True),
        r_g_b_m=_vec3(b.vector("r_g_b_m", 3)),
        r_b_b_m=_vec3(b.vector("r_b_b_m", 3)),
        inertia_cg_kg_m2=_vec3(b.vector("inertia_cg_kg_m2", 3, low=1e-9)),
        added_mass=_vec6(b.vector("added_mass", 6, low=0.0)),
        damping_linear=_vec6(b.vector("damping_linear", 6, low=0.0)),
        damping_quadratic=_vec6(b.vector("damping_quadratic", 6, low=0.0)),
    )
    b.finish()
    for i in range(6):
        if body.damping_linear[i] == 0.0 and body.damping_quadratic[i] == 0.0:
            raise SimConfigError(
                path, f"body.damping_linear[{i}]",
                "each DOF needs some linear or quadratic damping", 0.0,
            )

    t = top.child("thrusters")
    thrusters = ThrusterModelConfig(
        time_constant_s=t.real("time_constant_s", 0.05, low=0.0),
        supply_voltage_v=t.number("supply_voltage_v", None, low=0.0, low_open=True,
                                  allow_none=True),
    )
    t.finish()

    tm = top.child("timing")
    timing = TimingConfig(
        physics_rate_hz=tm.real("physics_rate_hz", 200.0, low=100.0),
        telemetry_rate_hz=tm.real("telemetry_rate_hz", 25.0, low=0.0, low_open=True),
        override_timeout_s=tm.real("override_timeout_s", 1.0, low=0.0, low_open=True),
        status_interval_s=tm.real("status_interval_s", 5.0, low=0.0, low_open=True),
    )
    tm.finish()
    check_rates(timing, path, "timing.telemetry_rate_hz")

    ini = top.child("initial")
    initial = InitialState(
        position_ned_m=_vec3(ini.vector("position_ned_m", 3, (0.0, 0.0, 0.0))),
        attitude_deg=_vec3(ini.vector("attitude_deg", 3, (0.0, 0.0, 0.0))),
    )
    ini.finish()
    if abs(initial.attitude_deg[1]) >= 80.0:
        raise SimConfigError(path, "initial.attitude_deg[1]",
                             "pitch must be within ±80° (Euler angles are singular at ±90°)",
                             initial.attitude_deg[1])
    autopilot = _parse_autopilot(top.child("autopilot"))
    top._seen.add("battery")
    default_v = vehicle.supply_voltage_v if thrusters.supply_voltage_v is None else (
        thrusters.supply_voltage_v)
    battery = parse_battery(top.raw.get("battery"), path, default_v,
                            vehicle.curve_table.voltage_range_v)
    top.finish()
    return SimConfig(path, vehicle, body, thrusters, timing, initial, autopilot, battery)


def _parse_autopilot(ap: _Reader) -> AutopilotConfig:
    raw_params = ap.raw.get("params", {})
    ap._seen.add("params")
    if not isinstance(raw_params, Mapping):
        raise SimConfigError(ap.path, ap._full("params"), "must be a mapping of NAME: value",
                             raw_params)
    known = known_param_names()
    params: dict[str, float] = {}
    for name, value in raw_params.items():
        key = ap._full(f"params.{name}")
        if name not in known:
            raise SimConfigError(ap.path, key, "unknown parameter", name)
        params[str(name)] = ap._check(key, value, None, False)
    receiver_text = ap.raw.get("rc_receiver", RcReceiver.NONE.value)
    ap._seen.add("rc_receiver")
    try:
        receiver = RcReceiver(receiver_text)
    except ValueError:
        choices = ", ".join(r.value for r in RcReceiver)
        raise SimConfigError(ap.path, ap._full("rc_receiver"), f"must be one of {choices}",
                             receiver_text) from None
    script = ap.raw.get("script", False)
    ap._seen.add("script")
    if not isinstance(script, bool):
        raise SimConfigError(ap.path, ap._full("script"), "must be true or false", script)
    root = ap.raw.get("ftp_root")
    ap._seen.add("ftp_root")
    if root is not None and (not isinstance(root, str) or not root):
        raise SimConfigError(ap.path, ap._full("ftp_root"), "must be a directory path or null",
                             root)
    ap.finish()
    return AutopilotConfig(
        params=MappingProxyType(params), rc_receiver=receiver, script=script,
        ftp_root=None if root is None else Path(ap.path).parent / root)


def check_rates(timing: TimingConfig, path: str, key: str) -> None:
    """The telemetry period must be a whole number of integration steps."""
    ratio = timing.physics_rate_hz / timing.telemetry_rate_hz
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
        raise SimConfigError(
            path, key,
            f"must divide physics_rate_hz ({timing.physics_rate_hz:g}) a whole number of times",
            timing.telemetry_rate_hz,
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
        raise SimConfigError(name, exc.where, exc.reason, NO_VALUE) from exc
    return parse_sim_config(raw, name)
