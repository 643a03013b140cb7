"""The vehicle file (`config/bluerov2.yaml`), declared once: one frozen dataclass per mapping.

Each field carries its type, default, bounds and description (pydantic dataclasses, the value
types of `allocator.declare`); the same declarations validate the file and render
`docs/vehicle-reference.md` (`allocator.declare_reference`). What a single key cannot say is
checked after them, by `allocator.vehicle_config.load_vehicle` (thruster names and subsystem
membership) and `allocator.geometry.validate_vehicle` (channels, rank, the PWM order, the supply
voltage against the thrust table).

Imported by `load_vehicle` when it reads a file, not by ``import allocator`` (pydantic costs
some 120 ms to import; the allocator alone is numpy).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Annotated, Any, Literal

import pydantic.dataclasses
from pydantic import AfterValidator, BeforeValidator, Field, TypeAdapter

from allocator.declare import SECTION, Flag, Int, Real, Text
from allocator.geometry import DOF_NAMES

__all__ = ["DEFAULTABLE_KEYS", "VEHICLE_FILE", "DynamicsSection", "PwmSection", "SubsystemEntry",
           "ThrusterEntry", "VehicleFile"]


def _vector3(value: object) -> tuple[float, float, float]:
    ok = isinstance(value, list | tuple) and len(value) == 3 and all(
        isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
        for x in value)
    if not ok:
        raise ValueError("must be a list of 3 finite numbers")
    assert isinstance(value, list | tuple)
    return (float(value[0]), float(value[1]), float(value[2]))


def _unit(value: tuple[float, float, float]) -> tuple[float, float, float]:
    if abs(math.sqrt(sum(x * x for x in value)) - 1.0) > 1e-3:
        raise ValueError("must be a unit vector (norm within 1e-3 of 1)")
    return value


def _dof(value: object) -> object:
    if not isinstance(value, str) or value not in DOF_NAMES:
        raise ValueError(f"must be one of {list(DOF_NAMES)}")
    return value


def _positive6(value: object) -> tuple[float, ...]:
    ok = isinstance(value, list | tuple) and len(value) == 6 and all(
        isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) and x >= 0.0
        for x in value)
    if not ok:
        raise ValueError("must be a list of 6 finite numbers >= 0")
    assert isinstance(value, list | tuple)
    return tuple(float(x) for x in value)


def _positive3(value: tuple[float, float, float]) -> tuple[float, float, float]:
    if min(value) <= 0.0:
        raise ValueError("must be 3 numbers > 0")
    return value


Vector3 = Annotated[tuple[float, float, float], BeforeValidator(_vector3)]
Positive3 = Annotated[Vector3, AfterValidator(_positive3)]
Positive6 = Annotated[tuple[float, ...], BeforeValidator(_positive6)]
Direction = Annotated[Vector3, AfterValidator(_unit)]
DofLetter = Annotated[str, BeforeValidator(_dof)]


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class PwmSection:
    """The PWM range the autopilot's outputs take, µs (min < neutral < max)."""

    min_us: Int = Field(default=1100, description="PWM at full reverse thrust, µs")
    neutral_us: Int = Field(default=1500, description="PWM at zero thrust, µs")
    max_us: Int = Field(default=1900, description="PWM at full forward thrust, µs")


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class ThrusterEntry:
    """One fixed thruster (after `thruster_defaults` filled in the keys it does not give)."""

    name: Text = Field(description="unique name, used by `subsystems`")
    channel: Int = Field(ge=1, description="the autopilot output (1-based), unique")
    r_b_m: Vector3 = Field(description="position in body axes from the geometry origin, m")
    d_b: Direction = Field(description=(
        "direction of the force a positive thrust makes, body axes (unit vector; normalised)"))
    f_max_n: Real = Field(gt=0.0, description="largest forward thrust, N")
    f_min_n: Real = Field(lt=0.0, description="largest reverse thrust (negative), N")
    curve: Literal["t200"] = Field(default="t200", description="the thrust curve (T200)")
    reversed: Flag = Field(default=False, description=(
        "positive thrust along d_b needs a PWM below neutral (the propeller is mirrored)"))


# thruster_defaults may give every key of a thruster but the two that must differ per thruster
DEFAULTABLE_KEYS = frozenset(f.name for f in dataclasses.fields(ThrusterEntry)) - {"name",
                                                                                  "channel"}


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class SubsystemEntry:
    """Thrusters allocated together for some DOFs; every thruster in exactly one subsystem,
    every DOF in at most one."""

    name: Text = Field(description="the subsystem's name (telemetry `ALLOC_SC_<name>`)")
    dofs: tuple[DofLetter, ...] = Field(min_length=1, description=(
        "the DOFs it controls, by letter: X Y Z (forces) K M N (moments)"))
    thrusters: tuple[Text, ...] = Field(min_length=1, description="its thrusters, by name")


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)
class DynamicsSection:
    """What the pilot assists' loops are designed on (docs/assist.md §2): how much the vehicle
    resists being accelerated. Without it the assists take the standard BlueROV2's figures."""

    mass_kg: Real = Field(gt=0.0, description="mass in air, kg")
    inertia_kg_m2: Positive3 = Field(description="Ix, Iy, Iz about the centre of mass, kg·m²")
    added_mass: Positive6 = Field(description=(
        "added mass magnitudes -X_u̇, -Y_v̇, -Z_ẇ (kg), -K_ṗ, -M_q̇, -N_ṙ (kg·m²)"))
    thruster_time_constant_s: Real = Field(default=0.05, ge=0.0, le=1.0, description=(
        "the thrusters' first-order spin-up time constant, s"))


@pydantic.dataclasses.dataclass(frozen=True, config=SECTION, kw_only=True)
class VehicleFile:
    """The file itself: what a vehicle file may hold."""

    name: Text = Field(description="the vehicle's name")
    supply_voltage_v: Real = Field(default=16.0, description=(
        "battery voltage the thrust curve is read at, V (within the thrust table's range)"))
    pwm: PwmSection = Field(default_factory=PwmSection)
    curve_table: Text = Field(description=(
        "the thrust table (CSV voltage_V, pwm_us, force_kgf), relative to this file"))
    thruster_defaults: dict[str, Any] = Field(
        default_factory=dict, json_schema_extra={"default": {}}, description=(
        "keys every thruster takes unless it gives its own (any thruster key but name, "
        "channel)"))
    thrusters: tuple[ThrusterEntry, ...] = Field(min_length=1, description="the thrusters")
    subsystems: tuple[SubsystemEntry, ...] = Field(
        min_length=1, description="the allocation subsystems")
    dynamics: DynamicsSection | None = Field(default=None, description=(
        "mass, inertia and added mass for the assists' loop design (optional)"))


VEHICLE_FILE = TypeAdapter(VehicleFile)
