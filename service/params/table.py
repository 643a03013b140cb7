"""The daemon's tunable parameters (MAVLink component 191, MQTT) and how each one applies live.

All values are REAL32; enums are encoded as whole numbers. Each parameter's meaning, unit,
range and default is declared once, below (and in the modules it imports); `docs/parameters.md`
and the ground-station metadata `config/rovalloc-params.json` are generated from these
declarations (`make param-metadata`, `service.params.reference`, `service.params.metadata`).

Parameters seeded from the configuration take their ranges from `service.config.declare`:
`PARAM_RANGES` bounds both the parameter and the daemon-config key that seeds it, and the
vehicle-seeded ones (SUPPLY_V, THRn_FMAX, THRn_FMIN) refuse a vehicle value outside their range
with a `ConfigError` naming the vehicle file. No configured value is ever clamped silently.

Pilot and timing parameters apply at once; the allocation ones (`Effect.ALLOCATOR`) need a new
`Allocator`, which the daemon builds off the hot path (`build_allocator` in a worker thread)
and swaps in atomically. The validator refuses a change that would leave a subsystem with no
thruster at all.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from allocator import Allocator, DirectionPolicy, Distribution, Feasibility, Vehicle
from service.errors import ConfigError
from service.params.assist_params import assist_param_specs
from service.params.effect import Effect
from service.params.failsafe_params import failsafe_action_spec
from service.params.motor_dir import DIRECTIONS, motor_dir_name
from service.params.ranges import seeded
from service.params.registry import ParameterRegistry, ParamSpec, Validator
from service.params.slew_params import slew_param_specs
from service.pilot.gain import (
    GAIN_DEFAULT,
    GAIN_MAX,
    GAIN_MIN,
    GAIN_PARAMS,
    GAIN_STEPS,
    GainLimits,
    gain_limits_problem,
)

if TYPE_CHECKING:
    # type-only: service.config imports this package's ranges at load time
    from service.config.daemon_config import ServiceConfig
    from service.pilot.mapping import PilotMapper

__all__ = [
    "BATTERY_PARAMS",
    "DIRECTION_CODES",
    "DISTRIBUTION_CODES",
    "FEASIBILITY_CODES",
    "OUT_MAX_HZ_DEFAULT",
    "SCALE_NAMES",
    "AllocatorSpec",
    "Effect",
    "allocator_spec",
    "apply_pilot",
    "build_allocator",
    "build_specs",
    "effect_of",
    "make_validator",
    "spec_values",
]

FEASIBILITY_CODES: dict[int, Feasibility] = {
    0: Feasibility.NONE,
    1: Feasibility.GARUS,
    2: Feasibility.EXACT,
}
DISTRIBUTION_CODES: dict[int, Distribution] = {
    0: Distribution.PSEUDO_INVERSE,
    1: Distribution.MIN_NORM,
}
DIRECTION_CODES: dict[int, DirectionPolicy] = {
    0: DirectionPolicy.PER_SUBSYSTEM,
    1: DirectionPolicy.WHOLE_WRENCH,
}
BATTERY_PARAMS = frozenset(("BATT_FOLLOW", "BATT_THRESH", "BATT_STALE"))
SCALE_NAMES = ("SCALE_X", "SCALE_Y", "SCALE_Z", "SCALE_K", "SCALE_M", "SCALE_N")
_THRUST_MIN_N = 1.0  # a bound closer to zero than 1 N leaves a thruster nothing to give
_THRUST_LIMIT_N = 100.0  # above a T200's 65.9 N at 20 V (bluerov2-t200.md §1.3), room for others
_ON_OFF = {0: "off", 1: "on"}
# A 50 Hz pilot sets the pace alone (service.daemon.pacing); 75 leaves room for its jitter and for a
# refresh now and then, and holds a 1,000 Hz input stream to what a serial link carries.
OUT_MAX_HZ_DEFAULT = 75.0


def _code_of(table: Mapping[int, object], member: object) -> int:
    return next(code for code, m in table.items() if m is member)


def build_specs(config: ServiceConfig, vehicle: Vehicle) -> list[ParamSpec]:
    """The parameter specs for this config and vehicle; defaults come from both files."""
    specs = [
        ParamSpec(
            "ALLOC_FEAS",
            _code_of(FEASIBILITY_CODES, config.allocation.feasibility),
            0,
            2,
            "Stage-1 feasibility: 0 none, 1 garus (octahedron), 2 exact (attainable set)",
            choices={c: f.value for c, f in FEASIBILITY_CODES.items()},
            effect=Effect.ALLOCATOR,
        ),
        ParamSpec(
            "ALLOC_DIST",
            _code_of(DISTRIBUTION_CODES, config.allocation.distribution),
            0,
            1,
            "Stage-2 distribution: 0 pseudo-inverse, 1 minimum norm inside the bounds",
            choices={c: d.value for c, d in DISTRIBUTION_CODES.items()},
            effect=Effect.ALLOCATOR,
        ),
        ParamSpec(
            "ALLOC_COUPLE",
            1 if config.allocation.compensate_coupling else 0,
            0,
            1,
            "Later subsystems cancel earlier ones' cross-coupling (roll from sway): 0 off, 1 on",
            choices=_ON_OFF,
            effect=Effect.ALLOCATOR,
        ),
        ParamSpec(
            "ALLOC_DIR",
            _code_of(DIRECTION_CODES, config.allocation.direction_policy),
            0,
            1,
            "Saturation: 0 each subsystem its own scale, 1 one scale (the wrench's direction kept)",
            choices={c: p.value for c, p in DIRECTION_CODES.items()},
            effect=Effect.ALLOCATOR,
        ),
    ]
    for name, dof in zip(SCALE_NAMES, "XYZKMN", strict=True):
        specs.append(ParamSpec(name, 1.0, 0.0, 1.0,
                               f"Part of the full-stick {dof} demand, fraction",
                               effect=Effect.PILOT))
    specs += slew_param_specs()
    # the table's range is what the allocator can interpolate; the vehicle file's voltage was
    # checked against it when the vehicle was loaded
    v_low, v_high = vehicle.curve_table.voltage_range_v
    specs += [
        seeded("PILOT_DZ", config, "pilot.deadzone", config.pilot.deadzone,
                "Stick deadzone, fraction", Effect.PILOT),
        seeded("PILOT_EXPO", config, "pilot.expo", config.pilot.expo,
                "Stick expo: 0 linear, 1 cubic", Effect.PILOT),
        seeded("FS_TIMEOUT", config, "failsafe.timeout_s", config.failsafe.timeout_s,
                "Pilot-input failsafe timeout, s", Effect.FAILSAFE),
        failsafe_action_spec(config.failsafe.action),
        seeded("FS_HOLD_S", config, "failsafe.hold_s", config.failsafe.hold_s,
                "Failsafe depth hold: neutral after holding this long, s", Effect.FAILSAFE),
        *_gain_specs(config),
        ParamSpec(
            "SUPPLY_V",
            vehicle.supply_voltage_v,
            v_low,
            v_high,
            "Supply voltage for the thruster curve without battery telemetry (BATT_FOLLOW), V",
            effect=Effect.ALLOCATOR,
        ),
        seeded("OUT_RATE_HZ", config, "output.rate_hz", config.output.rate_hz,
                "Output refresh rate, Hz", Effect.OUTPUT_RATE),
        ParamSpec(
            "OUT_MAX_HZ",
            OUT_MAX_HZ_DEFAULT,
            1.0,
            400.0,
            "Most output frames per second with new input (more waits for the next slot), Hz",
            effect=Effect.OUTPUT_RATE,
        ),
        ParamSpec("BATT_FOLLOW", 1 if config.battery.follow else 0, 0, 1,
                  "Thruster curve at the autopilot's battery voltage: 0 off (SUPPLY_V), 1 on",
                  choices=_ON_OFF, effect=Effect.BATTERY),
        seeded("BATT_THRESH", config, "battery.threshold_v", config.battery.threshold_v,
                "Battery voltage change that rebuilds the allocator, V", Effect.BATTERY),
        seeded("BATT_STALE", config, "battery.stale_s", config.battery.stale_s,
                "No battery voltage this long: back to SUPPLY_V, s", Effect.BATTERY),
    ]
    for i, thruster in enumerate(vehicle.thrusters, start=1):
        f_max = float(thruster.f_max_n)
        f_min = float(thruster.f_min_n)
        key = f"thrusters[{i - 1}]"
        if f_max < _THRUST_MIN_N:
            raise ConfigError(vehicle.source, f"{key}.f_max_n", f_max,
                              f"must be >= {_THRUST_MIN_N:g} N (the range of THR{i}_FMAX)")
        if f_min > -_THRUST_MIN_N:
            raise ConfigError(vehicle.source, f"{key}.f_min_n", f_min,
                              f"must be <= -{_THRUST_MIN_N:g} N (the range of THR{i}_FMIN)")
        # one magnitude limit for both bounds: reversing a thruster (MOTn_DIR) mirrors them
        limit_n = max(_THRUST_LIMIT_N, f_max, -f_min)
        specs += [
            ParamSpec(
                f"THR{i}_FMAX",
                f_max,
                _THRUST_MIN_N,
                limit_n,
                f"Thruster {i} ({thruster.name}) upper thrust bound, N",
                effect=Effect.ALLOCATOR,
            ),
            ParamSpec(
                f"THR{i}_FMIN",
                f_min,
                -limit_n,
                -_THRUST_MIN_N,
                f"Thruster {i} ({thruster.name}) lower (reverse) thrust bound, N",
                effect=Effect.ALLOCATOR,
            ),
            ParamSpec(
                f"THR{i}_ENABLE",
                1,
                0,
                1,
                f"Thruster {i} ({thruster.name}) used by the allocation (0 removes it)",
                choices=_ON_OFF,
                effect=Effect.ALLOCATOR,
            ),
            ParamSpec(
                motor_dir_name(i),
                -1 if thruster.reversed else 1,
                -1,
                1,
                f"Thruster {i} ({thruster.name}) direction: 1 normal, -1 reversed (PWM mirrored)",
                choices=DIRECTIONS,
                effect=Effect.MOTOR_DIRECTION,
            ),
        ]
    return specs + assist_param_specs()


def _gain_specs(config: ServiceConfig) -> list[ParamSpec]:
    gain = config.pilot.gain
    specs = [seeded(GAIN_DEFAULT, config, "pilot.gain.default", gain.default,
                     "Pilot gain at start (times the sticks' demand), fraction", Effect.PILOT),
             seeded(GAIN_MIN, config, "pilot.gain.min", gain.min,
                     "Lowest pilot gain a gain button reaches, fraction", Effect.PILOT),
             seeded(GAIN_MAX, config, "pilot.gain.max", gain.max,
                     "Highest pilot gain a gain button reaches, fraction", Effect.PILOT),
             seeded(GAIN_STEPS, config, "pilot.gain.steps", gain.steps,
                     "Pilot gain steps from min to max (1: always the default)", Effect.PILOT,
                     integer=True)]
    return specs


def effect_of(registry: ParameterRegistry, name: str) -> Effect:
    """Which part of the daemon a change of `name` touches: the effect its declaration carries.

    Raises KeyError for a name that is not a parameter of `registry`, or one declared without
    an effect (nothing in the daemon would act on its change).
    """
    effect = registry.spec(name).effect  # KeyError: not a parameter
    if effect is None:
        raise KeyError(f"{name}: declared without an effect")
    return effect


def apply_pilot(mapper: PilotMapper, values: Mapping[str, float]) -> None:
    """Copy the pilot parameters from `values` into the live mapper."""
    for dof, name in enumerate(SCALE_NAMES):
        mapper.set_scale(dof, values[name])
    mapper.deadzone = values["PILOT_DZ"]
    mapper.expo = values["PILOT_EXPO"]
    mapper.set_gain_limits(GainLimits.from_params(values))


@dataclass(frozen=True)
class AllocatorSpec:
    """Everything a new Allocator is built from (compare two to know whether to rebuild)."""

    feasibility: Feasibility
    distribution: Distribution
    compensate_coupling: bool
    supply_voltage_v: float
    direction_policy: DirectionPolicy
    enabled: tuple[bool, ...]
    f_min_n: tuple[float, ...]
    f_max_n: tuple[float, ...]
    reversed: tuple[bool, ...]  # MOTn_DIR = -1


def allocator_spec(values: Mapping[str, float], n_thrusters: int) -> AllocatorSpec:
    """The allocator settings held in a parameter set."""
    idx = range(1, n_thrusters + 1)
    return AllocatorSpec(
        feasibility=FEASIBILITY_CODES[int(values["ALLOC_FEAS"])],
        distribution=DISTRIBUTION_CODES[int(values["ALLOC_DIST"])],
        compensate_coupling=values["ALLOC_COUPLE"] >= 0.5,
        supply_voltage_v=values["SUPPLY_V"],
        direction_policy=DIRECTION_CODES[int(values["ALLOC_DIR"])],
        enabled=tuple(values[f"THR{i}_ENABLE"] >= 0.5 for i in idx),
        f_min_n=tuple(values[f"THR{i}_FMIN"] for i in idx),
        f_max_n=tuple(values[f"THR{i}_FMAX"] for i in idx),
        reversed=tuple(values[motor_dir_name(i)] < 0.0 for i in idx),
    )


def spec_values(spec: AllocatorSpec) -> dict[str, float]:
    """The parameter values that encode `spec` (inverse of `allocator_spec`)."""
    values = {
        "ALLOC_FEAS": float(_code_of(FEASIBILITY_CODES, spec.feasibility)),
        "ALLOC_DIST": float(_code_of(DISTRIBUTION_CODES, spec.distribution)),
        "ALLOC_COUPLE": 1.0 if spec.compensate_coupling else 0.0,
        "ALLOC_DIR": float(_code_of(DIRECTION_CODES, spec.direction_policy)),
        "SUPPLY_V": spec.supply_voltage_v,
    }
    for i, (on, f_min, f_max, rev) in enumerate(
        zip(spec.enabled, spec.f_min_n, spec.f_max_n, spec.reversed, strict=True), start=1
    ):
        values[f"THR{i}_ENABLE"] = 1.0 if on else 0.0
        values[f"THR{i}_FMIN"] = f_min
        values[f"THR{i}_FMAX"] = f_max
        values[motor_dir_name(i)] = -1.0 if rev else 1.0
    return values


def build_allocator(vehicle: Vehicle, spec: AllocatorSpec) -> Allocator:
    """A new Allocator for `spec` (CPU work: call it in a worker thread, not on the hot path).

    A thruster's direction is the allocator's to know (`allocator.Thruster.reversed`): it
    mirrors the PWM and gives the curve's weaker side to positive thrust along ``d_b``, so the
    bounds and the asymmetric curve stay right; output stages only send what it computed.
    """
    tuned = vehicle
    for i, thruster in enumerate(vehicle.thrusters):
        if (thruster.f_min_n != spec.f_min_n[i] or thruster.f_max_n != spec.f_max_n[i]
                or thruster.reversed != spec.reversed[i]):
            tuned = tuned.with_thruster(i, f_min_n=spec.f_min_n[i], f_max_n=spec.f_max_n[i],
                                        reversed_=spec.reversed[i])
    return Allocator(
        tuned,
        feasibility=spec.feasibility,
        distribution=spec.distribution,
        enabled=spec.enabled,
        supply_voltage_v=spec.supply_voltage_v,
        compensate_coupling=spec.compensate_coupling,
        direction_policy=spec.direction_policy,
    )


def make_validator(vehicle: Vehicle) -> Validator:
    """A registry validator refusing to disable every thruster of a subsystem.

    Losing DOFs (one vertical left) is allowed on purpose: after a thruster fault the pilot
    keeps what authority remains, and the allocation reports what it cannot achieve.
    """

    def validate(name: str, value: float, proposed: Mapping[str, float]) -> str | None:
        if name in GAIN_PARAMS:
            return gain_limits_problem(proposed)
        if not name.endswith("_ENABLE"):
            return None
        for sub in vehicle.subsystems:
            if not any(proposed[f"THR{j + 1}_ENABLE"] >= 0.5 for j in sub.thrusters):
                return f"subsystem {sub.name} would have no thruster left"
        return None

    return validate
