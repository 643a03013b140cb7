"""What the page draws from files, computed once at start: the vehicle and the parameter table.

The vehicle: every thruster's position, direction, number, output and reversal, its thrust
bounds, and per subsystem the slices of its attainable set that `rovalloc envelope` draws
(the zonogon of each pair of the subsystem's DOFs, with Garus' octahedron's cross-section).
The parameters: the same declarations `config/rovalloc-params.json` is generated from
(`service.params.metadata`), grouped as the page shows them.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from allocator import DOF_INDEX, DOF_NAMES, Allocator, Vehicle
from allocator.envelope import zonogon
from allocator.feasibility import garus_tau_max, symmetric_limits
from service.config.daemon_config import ServiceConfig
from service.params.metadata import parameter_metadata
from service.params.table import build_specs

__all__ = ["GROUPS", "group_of", "parameter_groups", "vehicle_drawing"]

#: (group, the name prefixes that belong to it), in the page's order.
GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("pilot", ("PILOT_", "JS_GAIN_", "SLEW_", "SCALE_")),
    ("allocation", ("ALLOC_", "OUT_")),
    ("assists", ("AS_",)),
    ("failsafe", ("FS_",)),
    ("battery", ("BATT_", "SUPPLY_")),
    ("thrusters", ("THR", "MOT")),
)


def group_of(name: str) -> str:
    """The page's group of a parameter ("other" when no prefix fits)."""
    for group, prefixes in GROUPS:
        if name.startswith(prefixes):
            return group
    return "other"


def parameter_groups(config: ServiceConfig, vehicle: Vehicle) -> dict[str, list[dict[str, Any]]]:
    """The metadata entries (name, shortDesc, longDesc, units, min, max, default, values) by
    group, in the declarations' order."""
    doc = parameter_metadata(build_specs(config, vehicle))
    out: dict[str, list[dict[str, Any]]] = {g: [] for g, _ in GROUPS}
    for entry in doc["parameters"]:
        out.setdefault(group_of(entry["name"]), []).append(entry)
    return out


def vehicle_drawing(vehicle: Vehicle, config_path: Path | None = None) -> dict[str, Any]:
    """Geometry and attainable-set slices as plain JSON data."""
    alloc = Allocator(vehicle)
    thrusters = [{
        "number": i + 1, "name": t.name, "r_b_m": [float(v) for v in t.r_b_m],
        "d_b": [float(v) for v in t.d_b], "channel": t.channel, "reversed": bool(t.reversed),
        "f_min_n": float(alloc.f_min_n[i]), "f_max_n": float(alloc.f_max_n[i]),
        "pwm_min_us": vehicle.pwm_min_us, "pwm_neutral_us": vehicle.pwm_neutral_us,
        "pwm_max_us": vehicle.pwm_max_us,
    } for i, t in enumerate(vehicle.thrusters)]
    slices = []
    for sub in vehicle.subsystems:
        members = list(sub.thrusters)
        lo, hi = alloc.f_min_n[members], alloc.f_max_n[members]
        names = [DOF_NAMES[d] for d in sub.dofs]
        for a, b in itertools.combinations(names, 2):
            t_mat = vehicle.B[np.ix_([DOF_INDEX[a], DOF_INDEX[b]], members)]
            hull = zonogon(t_mat, lo, hi)
            ga, gb = garus_tau_max(t_mat, symmetric_limits(lo, hi))
            slices.append({"subsystem": sub.name, "dofs": [a, b],
                           "attainable": hull.tolist(), "garus": [float(ga), float(gb)]})
    return {"name": vehicle.name, "source": str(config_path or vehicle.source),
            "supply_voltage_v": vehicle.supply_voltage_v, "thrusters": thrusters,
            "subsystems": [{"name": s.name, "dofs": [DOF_NAMES[d] for d in s.dofs],
                            "thrusters": [i + 1 for i in s.thrusters]}
                           for s in vehicle.subsystems],
            "slices": slices}
