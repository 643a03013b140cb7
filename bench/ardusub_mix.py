"""ArduSub-style baseline: the VECTORED mixer with each motor clipped to ±1 after mixing.

What an ArduSub vehicle does with the same sticks, for comparison with the allocator: the
VECTORED frame's motor factors (ArduPilot ``libraries/AP_Motors/AP_Motors6DOF.cpp``, as tabulated
in the reference notes bluerov2-t200.md §2.1), each motor output clipped to [-1, 1], PWM =
neutral + motor · half range, thrust from the same T200 curve, wrench through the same geometry.
Standard BlueROV2 frame only (six thrusters in ArduSub order). Used by ``bench/allocator.py`` and
the end-to-end tests (``from bench.ardusub_mix import ...`` with the repository root on sys.path).
"""

from __future__ import annotations

import numpy as np

from allocator import Allocator, Vehicle

__all__ = ["ARDUSUB_VECTORED", "ardusub_baseline", "ardusub_wrench"]

# ArduSub VECTORED factors per motor: (roll, pitch, yaw, throttle, forward, lateral).
ARDUSUB_VECTORED = np.array([
    [0, 0, 1, 0, -1, 1], [0, 0, -1, 0, -1, -1], [0, 0, -1, 0, 1, 1], [0, 0, 1, 0, 1, -1],
    [1, 0, 0, -1, 0, 0], [-1, 0, 0, -1, 0, 0]], dtype=float)


def ardusub_wrench(vehicle: Vehicle, alloc: Allocator, sticks: np.ndarray) -> np.ndarray:
    """Achieved wrench (6,) for normalised sticks (roll, pitch, yaw, throttle up, forward,
    lateral), each in [-1, 1], through the clipped mix, the curve and the geometry."""
    motors = np.clip(ARDUSUB_VECTORED @ np.asarray(sticks, dtype=float), -1.0, 1.0)
    neutral = float(vehicle.pwm_neutral_us)
    half = np.where(motors >= 0.0, vehicle.pwm_max_us - neutral, neutral - vehicle.pwm_min_us)
    thrust = alloc.curve.thrust_from_pwm(neutral + half * motors)
    return np.asarray(vehicle.B @ thrust)


def ardusub_baseline(vehicle: Vehicle, alloc: Allocator, tau: np.ndarray,
                     axis_max: np.ndarray) -> np.ndarray:
    """Achieved wrench of the clipped ArduSub mix for demand tau (standard frame only).

    The sticks are the demand per axis over `axis_max` (the wrench at full stick).
    """
    # Sticks: roll K, pitch M, yaw N, throttle = -Z (up), forward X, lateral Y, each / axis max.
    order = [3, 4, 5, 2, 0, 1]
    sticks = np.array([tau[3], tau[4], tau[5], -tau[2], tau[0], tau[1]]) / np.where(
        axis_max[order] > 0, axis_max[order], 1.0)
    return ardusub_wrench(vehicle, alloc, sticks)
