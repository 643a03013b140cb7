"""Thrust allocation for multi-thruster underwater vehicles: pure numpy, no I/O at run time.

``from allocator import Vehicle, Allocator``: load a vehicle YAML with :func:`load_vehicle`, build
an :class:`Allocator` with the stage-1 and stage-2 methods, call :meth:`Allocator.allocate`
(one wrench) or :meth:`Allocator.allocate_batch` (N wrenches, row by row).
"""

from allocator.allocation import Allocation, BatchAllocation
from allocator.allocator import Allocator, effective_bounds
from allocator.errors import AllocatorError, VehicleConfigError
from allocator.geometry import DOF_INDEX, DOF_NAMES, Subsystem, Thruster, Vehicle, VehicleDynamics
from allocator.modes import DirectionPolicy, Distribution, Feasibility
from allocator.thruster_curve import CurveAtVoltage, ThrusterCurve
from allocator.vehicle_config import load_thruster_curve, load_vehicle

__all__ = [
    "DOF_INDEX",
    "DOF_NAMES",
    "Allocation",
    "Allocator",
    "AllocatorError",
    "BatchAllocation",
    "CurveAtVoltage",
    "DirectionPolicy",
    "Distribution",
    "Feasibility",
    "Subsystem",
    "Thruster",
    "ThrusterCurve",
    "Vehicle",
    "VehicleConfigError",
    "VehicleDynamics",
    "effective_bounds",
    "load_thruster_curve",
    "load_vehicle",
]
