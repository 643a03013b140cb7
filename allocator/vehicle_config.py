"""Vehicle YAML (and the thrust table CSV it names) → validated :class:`Vehicle`.

The only module of the allocator that interprets files: configuration parsing at load time,
through the shared defensive reader (:mod:`allocator.yaml_loading`: size cap, UTF-8, no
aliases, bounded nesting). The vehicle file's keys are declared in :mod:`allocator.vehicle_file`
(types, defaults, bounds); here the thrusters take `thruster_defaults`, subsystems name their
thrusters, and the result is checked as a whole (:func:`allocator.geometry.validate_vehicle`).
Every error names the file, the key path and the offending value; unknown keys are errors.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from allocator.errors import NO_VALUE, AllocatorError, VehicleConfigError
from allocator.geometry import (
    DOF_INDEX,
    Subsystem,
    Thruster,
    Vehicle,
    VehicleDynamics,
    validate_vehicle,
)
from allocator.thruster_curve import ThrusterCurve
from allocator.yaml_loading import ConfigFileError, load_yaml_file, read_config_text

if TYPE_CHECKING:
    from allocator.vehicle_file import SubsystemEntry, ThrusterEntry

__all__ = ["KGF_N", "load_thruster_curve", "load_vehicle"]

#: Standard gravity, N per kgf (the table's force column is in kgf).
KGF_N = 9.80665

_MISSING = object()


def _merge_defaults(path: str, doc: Mapping[Any, Any], allowed: frozenset[str]) -> dict[Any, Any]:
    """The document with `thruster_defaults` filled into every thruster that lacks a key
    (a thruster's own keys win)."""
    defaults = doc.get("thruster_defaults", {})
    if not isinstance(defaults, Mapping):
        raise VehicleConfigError(path, "thruster_defaults", defaults, "must be a mapping")
    for k in defaults:
        if k not in allowed:
            raise VehicleConfigError(path, f"thruster_defaults.{k}", defaults[k], "unknown key")
    thrusters = doc.get("thrusters", _MISSING)
    if isinstance(thrusters, list):
        thrusters = [{**defaults, **t} if isinstance(t, Mapping) else t for t in thrusters]
    merged = {**doc, "thruster_defaults": dict(defaults)}
    if thrusters is not _MISSING:
        merged["thrusters"] = thrusters
    return merged


def _thruster(entry: ThrusterEntry) -> Thruster:
    d_b = np.array(entry.d_b)
    return Thruster(
        name=entry.name,
        r_b_m=np.array(entry.r_b_m),
        d_b=d_b / np.linalg.norm(d_b),  # exact unit length, so 0.7071-style entries are fine
        f_max_n=entry.f_max_n,
        f_min_n=entry.f_min_n,
        channel=entry.channel,
        curve=entry.curve,
        reversed=entry.reversed,
    )


def _subsystem(path: str, k: int, entry: SubsystemEntry, names: dict[str, int]) -> Subsystem:
    key = f"subsystems[{k}]"
    dofs: list[int] = []
    for j, dof in enumerate(entry.dofs):
        if DOF_INDEX[dof] in dofs:
            raise VehicleConfigError(path, f"{key}.dofs[{j}]", dof, "listed twice")
        dofs.append(DOF_INDEX[dof])
    members: list[int] = []
    for j, name in enumerate(entry.thrusters):
        if name not in names:
            raise VehicleConfigError(path, f"{key}.thrusters[{j}]",
                                     name, "must be the name of a thruster")
        if names[name] in members:
            raise VehicleConfigError(path, f"{key}.thrusters[{j}]", name, "listed twice")
        members.append(names[name])
    return Subsystem(name=entry.name, dofs=tuple(dofs), thrusters=tuple(members))


def load_thruster_curve(path: str | Path) -> ThrusterCurve:
    """Read a T200-style table (columns voltage_V, pwm_us, force_kgf; one row per point)."""
    src = str(path)
    try:
        text = read_config_text(path)
    except ConfigFileError as exc:
        raise VehicleConfigError(exc.path, exc.where, NO_VALUE, exc.reason) from exc
    rows = list(csv.DictReader(io.StringIO(text, newline="")))
    tables: dict[float, dict[float, float]] = {}
    for n, row in enumerate(rows, start=2):
        try:
            v, p, f = (float(row[c]) for c in ("voltage_V", "pwm_us", "force_kgf"))
        except (KeyError, TypeError, ValueError) as exc:
            raise VehicleConfigError(src, f"line {n}", dict(row),
                                     "needs numeric voltage_V, pwm_us, force_kgf") from exc
        if not all(math.isfinite(x) for x in (v, p, f)):
            # float() reads "nan" and "inf": a NaN thrust would reach the allocator's tables
            raise VehicleConfigError(src, f"line {n}",
                                     {k: row[k] for k in ("voltage_V", "pwm_us", "force_kgf")},
                                     "voltage_V, pwm_us and force_kgf must be finite numbers")
        tables.setdefault(v, {})[p] = f * KGF_N
    if not tables:
        raise VehicleConfigError(src, "<file>", NO_VALUE, "holds no rows")
    voltages = sorted(tables)
    grid = sorted(tables[voltages[0]])
    for v in voltages:
        if sorted(tables[v]) != grid:
            raise VehicleConfigError(src, f"voltage_V={v:g}", len(tables[v]),
                                     f"PWM values differ from the {voltages[0]:g} V table")
    thrust = [[tables[v][p] for p in grid] for v in voltages]
    try:
        return ThrusterCurve(voltages, grid, thrust, source=src)
    except AllocatorError as exc:  # too few points, non-increasing grid: name the file
        raise VehicleConfigError(src, "<file>", NO_VALUE, str(exc)) from exc


def load_vehicle(path: str | Path) -> Vehicle:
    """Load and validate a vehicle YAML; the curve table is resolved relative to the YAML file.

    Raises :class:`VehicleConfigError` naming file, key path and value.
    """
    # pydantic and the declarations load here, not at `import allocator` (numpy alone)
    from pydantic import ValidationError

    from allocator.declare import config_problem
    from allocator.vehicle_file import DEFAULTABLE_KEYS, VEHICLE_FILE, VehicleFile

    src = str(path)
    try:
        doc = load_yaml_file(path)
    except ConfigFileError as exc:
        raise VehicleConfigError(exc.path, exc.where, NO_VALUE, exc.reason) from exc
    if not isinstance(doc, Mapping):
        raise VehicleConfigError(src, "<top>", doc, "must be a mapping")
    try:
        parsed = VEHICLE_FILE.validate_python(
            _merge_defaults(src, doc, DEFAULTABLE_KEYS))
    except ValidationError as exc:
        problem = config_problem(exc, VehicleFile, indexed=True)
        raise VehicleConfigError(src, problem.key, problem.value, problem.reason) from exc
    thrusters = tuple(_thruster(t) for t in parsed.thrusters)
    names: dict[str, int] = {}
    for i, t in enumerate(thrusters):
        if t.name in names:
            raise VehicleConfigError(src, f"thrusters[{i}].name", t.name, "used twice")
        names[t.name] = i
    subsystems = tuple(_subsystem(src, k, s, names) for k, s in enumerate(parsed.subsystems))
    table_name = parsed.curve_table
    table_path = Path(table_name) if Path(table_name).is_absolute() else \
        Path(path).parent / table_name
    try:
        curve = load_thruster_curve(table_path)
    except VehicleConfigError as exc:
        raise VehicleConfigError(src, "curve_table", table_name, f"{exc}") from exc
    vehicle = Vehicle(
        name=parsed.name,
        thrusters=thrusters,
        subsystems=subsystems,
        supply_voltage_v=parsed.supply_voltage_v,
        pwm_min_us=parsed.pwm.min_us,
        pwm_neutral_us=parsed.pwm.neutral_us,
        pwm_max_us=parsed.pwm.max_us,
        curve_table=curve,
        source=src,
        dynamics=None if parsed.dynamics is None else VehicleDynamics(
            parsed.dynamics.mass_kg, parsed.dynamics.inertia_kg_m2,
            tuple(parsed.dynamics.added_mass), parsed.dynamics.thruster_time_constant_s),
    )
    validate_vehicle(vehicle)
    return vehicle
