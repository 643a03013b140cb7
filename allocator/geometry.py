"""Vehicle description: thrusters, subsystems and the effectiveness matrix they imply."""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from allocator.effectiveness import effectiveness_matrix, subsystem_matrix
from allocator.errors import VehicleConfigError
from allocator.thruster_curve import ThrusterCurve

__all__ = ["DOF_INDEX", "DOF_NAMES", "Subsystem", "Thruster", "Vehicle", "VehicleDynamics",
           "validate_vehicle"]

FloatArray = npt.NDArray[np.float64]

#: Wrench order (Fossen): forces X, Y, Z in N, moments K, M, N in N·m.
DOF_NAMES: tuple[str, ...] = ("X", "Y", "Z", "K", "M", "N")
DOF_INDEX: dict[str, int] = {name: i for i, name in enumerate(DOF_NAMES)}

# A subsystem's smallest singular value below this fraction of its largest counts as rank loss.
_RANK_RTOL = 1e-9


def _frozen_vector(values: npt.ArrayLike) -> FloatArray:
    arr = np.array(values, dtype=float).reshape(3)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Thruster:
    """One fixed thruster.

    ``d_b`` is the unit direction of the force a positive thrust produces (body frame), and
    ``f_min_n < 0 < f_max_n`` bound that thrust. ``reversed`` means positive thrust along ``d_b``
    needs a PWM below neutral (the PWM is mirrored), so the curve's weaker reverse side pushes along
    ``d_b``. ``channel`` is the 1-based autopilot output.
    """

    name: str
    r_b_m: FloatArray
    d_b: FloatArray
    f_max_n: float
    f_min_n: float
    channel: int
    curve: str = "t200"
    reversed: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "r_b_m", _frozen_vector(self.r_b_m))
        object.__setattr__(self, "d_b", _frozen_vector(self.d_b))


@dataclass(frozen=True)
class Subsystem:
    """Thrusters allocated together: ``dofs`` index DOF_NAMES, ``thrusters`` are 0-based."""

    name: str
    dofs: tuple[int, ...]
    thrusters: tuple[int, ...]

    @property
    def dof_names(self) -> tuple[str, ...]:
        """The controlled DOFs by name, e.g. ("X", "Y", "N")."""
        return tuple(DOF_NAMES[i] for i in self.dofs)


@dataclass(frozen=True)
class VehicleDynamics:
    """Rigid and added inertia of the vehicle (the vehicle file's ``dynamics``), for the pilot
    assists' loop design; the allocation itself never uses it."""

    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]  # Ix, Iy, Iz about the centre of mass
    added_mass: tuple[float, ...]  # -X_u̇, -Y_v̇, -Z_ẇ (kg), -K_ṗ, -M_q̇, -N_ṙ (kg·m²)
    thruster_time_constant_s: float = 0.05


@dataclass(frozen=True, eq=False, kw_only=True)
class Vehicle:
    """A validated vehicle: geometry, thrust limits, subsystems and the thruster curve.

    ``source`` is the file it was loaded from; it prefixes every validation message.
    """

    name: str
    thrusters: tuple[Thruster, ...]
    subsystems: tuple[Subsystem, ...]
    supply_voltage_v: float
    pwm_min_us: int = 1100
    pwm_neutral_us: int = 1500
    pwm_max_us: int = 1900
    curve_table: ThrusterCurve
    source: str = "<memory>"
    dynamics: VehicleDynamics | None = None  # None: the assists take the standard BlueROV2's

    @functools.cached_property
    def B(self) -> FloatArray:  # Fossen's symbol
        """Effectiveness matrix (6 × n), columns [d; r × d]; read-only."""
        b = effectiveness_matrix([t.r_b_m for t in self.thrusters], [t.d_b for t in self.thrusters])
        b.setflags(write=False)
        return b

    @property
    def n_thrusters(self) -> int:
        """Number of thrusters."""
        return len(self.thrusters)

    def subsystem_matrix(self, index: int) -> FloatArray:
        """Block T (d × n_sub) of B for subsystem ``index``."""
        sub = self.subsystems[index]
        return subsystem_matrix(self.B, sub.dofs, sub.thrusters)

    def with_thruster(self, index: int, *, f_min_n: float | None = None,
                      f_max_n: float | None = None, reversed_: bool | None = None) -> Vehicle:
        """A validated copy with new thrust limits or direction for thruster ``index``
        (0-based)."""
        if not 0 <= index < self.n_thrusters:
            raise VehicleConfigError(self.source, "thrusters", index, "no thruster with this index")
        old = self.thrusters[index]
        new = dataclasses.replace(
            old,
            f_min_n=old.f_min_n if f_min_n is None else float(f_min_n),
            f_max_n=old.f_max_n if f_max_n is None else float(f_max_n),
            reversed=old.reversed if reversed_ is None else bool(reversed_),
        )
        thrusters = (*self.thrusters[:index], new, *self.thrusters[index + 1:])
        vehicle = dataclasses.replace(self, thrusters=thrusters)
        validate_vehicle(vehicle)
        return vehicle


def _check_thruster(path: str, i: int, t: Thruster) -> None:
    key = f"thrusters[{i}]"
    if not (np.isfinite(t.f_max_n) and t.f_max_n > 0):
        raise VehicleConfigError(path, f"{key}.f_max_n", t.f_max_n, "must be > 0")
    if not (np.isfinite(t.f_min_n) and t.f_min_n < 0):
        raise VehicleConfigError(path, f"{key}.f_min_n", t.f_min_n, "must be < 0")
    if not np.all(np.isfinite(t.r_b_m)):
        raise VehicleConfigError(path, f"{key}.r_b_m", t.r_b_m.tolist(), "must be finite")
    norm = float(np.linalg.norm(t.d_b))
    if not (np.isfinite(norm) and abs(norm - 1.0) <= 1e-3):
        raise VehicleConfigError(path, f"{key}.d_b", t.d_b.tolist(), "must be a unit vector")
    if t.channel < 1:
        raise VehicleConfigError(path, f"{key}.channel", t.channel, "must be >= 1")


def _missing_dof(t_mat: FloatArray) -> int | None:
    """Position (within the subsystem's DOFs) of the first DOF the columns cannot produce."""
    d = t_mat.shape[0]
    if t_mat.shape[1] == 0:
        return 0
    scale = max(float(np.abs(t_mat).max()), 1e-300)
    s = np.linalg.svd(t_mat / scale, compute_uv=False)
    rank = int(np.sum(s > _RANK_RTOL * max(float(s[0]), 1e-300)))
    if rank == d:
        return None
    for i in range(d):
        e = np.zeros((d, 1))
        e[i, 0] = 1.0
        aug = np.hstack([t_mat / scale, e])
        s_aug = np.linalg.svd(aug, compute_uv=False)
        if int(np.sum(s_aug > _RANK_RTOL * float(s_aug[0]))) > rank:
            return i
    return 0  # unreachable in exact arithmetic: some unit vector lies outside a deficient range


def validate_vehicle(vehicle: Vehicle) -> None:
    """Check limits, channels, subsystem membership and rank; raise VehicleConfigError."""
    path = vehicle.source
    if not vehicle.thrusters:
        raise VehicleConfigError(path, "thrusters", [], "at least one thruster is needed")
    for i, t in enumerate(vehicle.thrusters):
        _check_thruster(path, i, t)
    channels = [t.channel for t in vehicle.thrusters]
    for i, c in enumerate(channels):
        if channels.index(c) != i:
            raise VehicleConfigError(path, f"thrusters[{i}].channel", c, "used twice")
    used_thrusters: dict[int, int] = {}
    used_dofs: dict[int, int] = {}
    for k, sub in enumerate(vehicle.subsystems):
        key = f"subsystems[{k}]"
        if not sub.dofs:
            raise VehicleConfigError(path, f"{key}.dofs", [], "must name at least one DOF")
        for j in sub.thrusters:
            if j in used_thrusters:
                raise VehicleConfigError(path, f"{key}.thrusters", vehicle.thrusters[j].name,
                                         f"thruster already in subsystems[{used_thrusters[j]}]")
            used_thrusters[j] = k
        for dof in sub.dofs:
            if dof in used_dofs:
                raise VehicleConfigError(path, f"{key}.dofs", DOF_NAMES[dof],
                                         f"DOF already controlled by subsystems[{used_dofs[dof]}]")
            used_dofs[dof] = k
        missing = _missing_dof(vehicle.subsystem_matrix(k))
        if missing is not None:
            raise VehicleConfigError(
                path, f"{key}.dofs",
                list(sub.dof_names),
                f"thrusters {[vehicle.thrusters[j].name for j in sub.thrusters]} cannot produce "
                f"{DOF_NAMES[sub.dofs[missing]]} independently of the other DOFs (rank-deficient)")
    for j, t in enumerate(vehicle.thrusters):
        if j not in used_thrusters:
            raise VehicleConfigError(path, f"thrusters[{j}]", t.name, "not used by any subsystem")
    lo, hi = vehicle.curve_table.voltage_range_v
    if not lo <= vehicle.supply_voltage_v <= hi:
        raise VehicleConfigError(path, "supply_voltage_v", vehicle.supply_voltage_v,
                                 f"must be within the thrust table's {lo:g}-{hi:g} V")
    if not vehicle.pwm_min_us < vehicle.pwm_neutral_us < vehicle.pwm_max_us:
        raise VehicleConfigError(path, "pwm",
                                 [vehicle.pwm_min_us, vehicle.pwm_neutral_us, vehicle.pwm_max_us],
                                 "need min_us < neutral_us < max_us")
