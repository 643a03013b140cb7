"""The simulation file (`config/sim_bluerov2.yaml`), declared once: a frozen dataclass a section.

Each field carries its type, default, bounds and description (pydantic dataclasses, the value
types of `allocator.declare`); the same declarations validate the file and render
`docs/sim-config-reference.md` (`simulator.config_reference`). `ThrusterModelConfig`,
`TimingConfig`, `InitialState`, `AutopilotConfig` and `PlantSection` are the sections the
simulation runs with (validated when built in code too); `BodySection` becomes the model's
`simulator.dynamics.BodyParameters`, which `PlantSection.vary_body` varies. What one key cannot
say (some damping on every DOF, the telemetry period a whole number of integration steps, the
pitch away from ±90°, a plant variation that keeps the volume positive and gives one scale per
thruster) is checked by `simulator.config.parse_sim_config` after them.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Annotated

import pydantic.dataclasses
from pydantic import AfterValidator, BeforeValidator, Field, TypeAdapter

from allocator.declare import SECTION, Flag, Real, RelativePath, Text
from simulator.ardusub.params import IdNames, ardusub_param_specs
from simulator.ardusub.rc_input import RcReceiver
from simulator.ardusub.script import script_param_specs
from simulator.dynamics import BodyParameters

__all__ = [
    "SIM_FILE",
    "AutopilotConfig",
    "BatterySection",
    "BodySection",
    "InitialState",
    "PlantSection",
    "SimFile",
    "ThrusterModelConfig",
    "TimingConfig",
    "known_param_names",
]


@functools.cache
def known_param_names() -> frozenset[str]:
    """Every parameter name the ArduSub flavour declares (both id naming schemes)."""
    specs = [*ardusub_param_specs(), *ardusub_param_specs(ids=IdNames.legacy()),
             *script_param_specs()]
    return frozenset(spec.name for spec in specs)


def _list_of(n: int) -> Callable[[object], object]:
    def check(value: object) -> object:
        if not isinstance(value, list | tuple) or len(value) != n:
            raise ValueError(f"must be a list of {n} numbers")
        return tuple(value)
    return check


def _known(name: str) -> str:
    if name not in known_param_names():
        raise ValueError("unknown parameter")
    return name


def _frozen(params: Mapping[str, float]) -> Mapping[str, float]:
    return MappingProxyType(dict(params))


_NonNegative = Annotated[Real, Field(ge=0.0)]
_Scale = Annotated[Real, Field(gt=0.0)]
Triple = Annotated[tuple[Real, Real, Real], BeforeValidator(_list_of(3))]
_Inertia = Annotated[tuple[Annotated[Real, Field(ge=1e-9)], Annotated[Real, Field(ge=1e-9)],
                           Annotated[Real, Field(ge=1e-9)]], BeforeValidator(_list_of(3))]
_Coefficients = Annotated[tuple[_NonNegative, _NonNegative, _NonNegative, _NonNegative,
                                _NonNegative, _NonNegative], BeforeValidator(_list_of(6))]
_ParamName = Annotated[str, AfterValidator(_known)]


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class BodySection:
    """Mass, geometry and hydrodynamic coefficients (SI units; Fossen's notation,
    `simulator.dynamics`). Added mass and damping are positive magnitudes in DOF order
    X Y Z K M N."""

    mass_kg: Real = Field(gt=0.0, description="mass, kg")
    volume_m3: Real = Field(ge=0.0, description="displaced volume, m³ (buoyancy rho g V)")
    rho_kg_m3: Real = Field(gt=0.0, description="water density, kg/m³")
    g_m_s2: Real = Field(gt=0.0, description="gravity, m/s²")
    r_g_b_m: Triple = Field(description="centre of gravity in body axes from the origin, m")
    r_b_b_m: Triple = Field(description="centre of buoyancy in body axes from the origin, m")
    inertia_cg_kg_m2: _Inertia = Field(
        description="moments of inertia about the CG, Ix Iy Iz, kg·m²")
    added_mass: _Coefficients = Field(
        description="added mass -X_u_dot .. -N_r_dot, kg and kg·m²")
    damping_linear: _Coefficients = Field(
        description="linear damping -X_u .. -N_r, N·s/m and N·m·s/rad")
    damping_quadratic: _Coefficients = Field(
        description="quadratic damping -X_u|u| .. -N_r|r|, N·s²/m² and N·m·s²/rad²")

    def parameters(self) -> BodyParameters:
        """The model's parameters."""
        return BodyParameters(self.mass_kg, self.volume_m3, self.rho_kg_m3, self.g_m_s2,
                              self.r_g_b_m, self.r_b_b_m, self.inertia_cg_kg_m2,
                              self.added_mass, self.damping_linear, self.damping_quadratic)


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class ThrusterModelConfig:
    """First-order thrust lag and the supply voltage the T200 curve is read at."""

    time_constant_s: Real = Field(default=0.05, ge=0.0,
                                  description="first-order lag of each thruster's thrust, s")
    supply_voltage_v: Real | None = Field(default=None, gt=0.0, description=(
        "voltage the thrust curve is read at, V; null: the vehicle file's supply voltage"))


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class PlantSection:
    """Variations of the body and the thrusters, for flying a controller on plants it was not
    tuned on: multipliers of the body's coefficients and of the thrust (all 1: the file as
    given), a net buoyancy and a thruster lag replacing the file's. Varied again in code
    (`SimConfig.with_plant`), the scales multiply."""

    mass_scale: _Scale = Field(default=1.0, description=(
        "multiplies the rigid-body mass; the volume follows, so that the net buoyancy stays "
        "the body's (unless buoyancy_n is given)"))
    added_mass_scale: _Scale = Field(default=1.0, description=(
        "multiplies the linear added mass (X Y Z)"))
    inertia_scale: _Scale = Field(default=1.0, description=(
        "multiplies the moments of inertia and the rotational added mass (K M N)"))
    damping_scale: _Scale = Field(default=1.0, description=(
        "multiplies every linear and quadratic damping coefficient"))
    thrust_scale: _Scale = Field(default=1.0, description=(
        "multiplies every thruster's thrust (the same PWM pushes this much harder)"))
    thrust_scale_by_thruster: tuple[_Scale, ...] | None = Field(default=None, description=(
        "one more multiplier per thruster, in the vehicle file's order, on top of "
        "thrust_scale; null: none"))
    buoyancy_n: Real | None = Field(default=None, description=(
        "net buoyancy B - W, N (positive floats): the volume is set for it; null: the body's"))
    thrust_time_constant_s: Annotated[Real, Field(ge=0.0)] | None = Field(
        default=None, description="replaces thrusters.time_constant_s, s; null: that key")

    def vary_body(self, body: BodyParameters) -> BodyParameters:
        """``body`` varied by this section.

        Raises:
            ValueError: the buoyancy asked for (or kept) needs a negative volume.
        """
        mass = body.mass_kg * self.mass_scale
        rho_g = body.rho_kg_m3 * body.g_m_s2
        if self.buoyancy_n is None:  # the net buoyancy kept: the volume follows the mass
            volume = body.volume_m3 + (mass - body.mass_kg) / body.rho_kg_m3
        else:
            volume = (mass * body.g_m_s2 + self.buoyancy_n) / rho_g
        if volume < 0.0:
            raise ValueError(f"leaves a negative volume ({volume:.4g} m³ for a mass of "
                             f"{mass:.4g} kg)")
        lin, rot = self.added_mass_scale, self.inertia_scale
        a = body.added_mass
        inertia = body.inertia_cg_kg_m2
        return dataclasses.replace(
            body, mass_kg=mass, volume_m3=volume,
            inertia_cg_kg_m2=(inertia[0] * rot, inertia[1] * rot, inertia[2] * rot),
            added_mass=(a[0] * lin, a[1] * lin, a[2] * lin, a[3] * rot, a[4] * rot, a[5] * rot),
            damping_linear=_scaled(body.damping_linear, self.damping_scale),
            damping_quadratic=_scaled(body.damping_quadratic, self.damping_scale))

    def thrust_scales(self, n_thrusters: int) -> tuple[float, ...]:
        """The multiplier of each of ``n_thrusters`` thrusters.

        Raises:
            ValueError: thrust_scale_by_thruster gives another number of scales.
        """
        each = self.thrust_scale_by_thruster or (1.0,) * n_thrusters
        if len(each) != n_thrusters:
            raise ValueError(f"must give one scale per thruster ({n_thrusters})")
        return tuple(self.thrust_scale * s for s in each)

    def then(self, later: PlantSection) -> PlantSection:
        """This variation followed by ``later``: scales multiply, ``later``'s buoyancy and
        time constant replace these when given. ``later.vary_body(self.vary_body(b))`` is
        ``self.then(later).vary_body(b)``."""
        mine, theirs = self.thrust_scale_by_thruster, later.thrust_scale_by_thruster
        if mine is not None and theirs is not None and len(mine) != len(theirs):
            raise ValueError("thrust_scale_by_thruster: the two give different numbers of scales")
        each = mine if theirs is None else theirs if mine is None else tuple(
            a * b for a, b in zip(mine, theirs, strict=True))
        return PlantSection(
            mass_scale=self.mass_scale * later.mass_scale,
            added_mass_scale=self.added_mass_scale * later.added_mass_scale,
            inertia_scale=self.inertia_scale * later.inertia_scale,
            damping_scale=self.damping_scale * later.damping_scale,
            thrust_scale=self.thrust_scale * later.thrust_scale,
            thrust_scale_by_thruster=each,
            buoyancy_n=self.buoyancy_n if later.buoyancy_n is None else later.buoyancy_n,
            thrust_time_constant_s=self.thrust_time_constant_s
            if later.thrust_time_constant_s is None else later.thrust_time_constant_s)


def _scaled(values: tuple[float, ...], k: float) -> tuple[float, float, float, float, float,
                                                          float]:
    v = tuple(x * k for x in values)
    return (v[0], v[1], v[2], v[3], v[4], v[5])


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class BatterySection:
    """A supply voltage falling during the run (`simulator.battery`): linear from start_v to
    end_v over drain_s of simulation time, then held; both inside the vehicle's thrust table."""

    start_v: Real | None = Field(default=None, description=(
        "V at t = 0; null: thrusters.supply_voltage_v (or the vehicle file's)"))
    end_v: Real | None = Field(default=None, description=(
        "V from drain_s on; null: start_v (a constant supply)"))
    drain_s: Real = Field(default=600.0, gt=0.0,
                          description="simulation seconds from start_v to end_v")


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class TimingConfig:
    """Integration and publication rates; the physics rate is a multiple of the telemetry rate."""

    physics_rate_hz: Real = Field(default=200.0, ge=100.0,
                                  description="RK4 integration rate, Hz")
    telemetry_rate_hz: Real = Field(default=25.0, gt=0.0, description=(
        "ATTITUDE, LOCAL_POSITION_NED, SERVO_OUTPUT_RAW, TAU_B rate, Hz (divides "
        "physics_rate_hz a whole number of times)"))
    override_timeout_s: Real = Field(default=1.0, gt=0.0, description=(
        "PX4 flavour's command timeout, s (ArduSub: its RC_OVERRIDE_TIME parameter)"))
    status_interval_s: Real = Field(default=5.0, gt=0.0,
                                    description="period of the status log line, s")

    @property
    def steps_per_output(self) -> int:
        """RK4 steps per telemetry (output) period."""
        return round(self.physics_rate_hz / self.telemetry_rate_hz)

    @property
    def dt_s(self) -> float:
        """Integration step (s)."""
        return 1.0 / self.physics_rate_hz


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class InitialState:
    """Start pose: NED position (m) and roll, pitch, yaw (degrees)."""

    position_ned_m: Triple = Field(default=(0.0, 0.0, 0.0),
                                   description="start position, north east down, m")
    attitude_deg: Triple = Field(default=(0.0, 0.0, 0.0), description=(
        "start roll, pitch, yaw, degrees (pitch within ±80°)"))


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class AutopilotConfig:
    """The simulated ArduSub's set-up: parameters, RC receiver, script, FTP file system."""

    params: Annotated[Mapping[_ParamName, Real], AfterValidator(_frozen)] = Field(
        default_factory=lambda: MappingProxyType({}), json_schema_extra={"default": {}},
        description="parameter values at start, NAME: value (names: simulator.ardusub)")
    rc_receiver: RcReceiver = Field(default=RcReceiver.NONE, description=(
        "the RC receiver: none (expired overrides are held), neutral (1500 µs on every "
        "channel) or no_pulse (0 on every channel)"))
    script: Flag = Field(default=False, description=(
        "rovalloc.lua is in the scripts folder at start"))
    ftp_root: RelativePath | None = Field(default=None, description=(
        "directory MAVLink FTP serves, relative to this file; null: an in-memory file system"))


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION, kw_only=True)
class SimFile:
    """The file itself: what a simulation file may hold."""

    vehicle: Text = Field(description=(
        "the vehicle file the daemon allocates for, relative to this file"))
    body: BodySection
    thrusters: ThrusterModelConfig = Field(default_factory=ThrusterModelConfig)
    plant: PlantSection = Field(default_factory=PlantSection)
    battery: BatterySection | None = Field(default=None, description=(
        "absent: a constant supply at thrusters.supply_voltage_v"))
    timing: TimingConfig = Field(default_factory=TimingConfig)
    initial: InitialState = Field(default_factory=InitialState)
    autopilot: AutopilotConfig = Field(default_factory=AutopilotConfig)


SIM_FILE: TypeAdapter[SimFile] = TypeAdapter(SimFile)
