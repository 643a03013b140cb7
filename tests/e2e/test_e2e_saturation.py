"""Full forward + full yaw, a demand no thruster set can meet: the direction survives.

With stage 1 `exact` and `garus` (switched live with PARAM_SET ALLOC_FEAS, as a ground
station would) the wrench the simulator applies (TAU_B) points within 1° of the demand. For
comparison, an ArduSub-style mix of the same sticks with each motor clipped to ±1
(bench/ardusub_mix.py) bends it by far more. On simulated time (`start_sim_stack`), a lockstep
simulation paced by the daemon's 200 Hz output.
"""

from __future__ import annotations

import numpy as np
import pytest

from allocator import Allocator, Distribution, Feasibility, Vehicle
from bench.ardusub_mix import ardusub_baseline
from service.config.daemon_config import load_service_config
from service.params.table import FEASIBILITY_CODES
from tests.e2e.e2e_helpers import angle_deg, arm, controlled_dofs, demanded, fly
from tests.support.procs import MavPeer
from tests.support.simstack import SimStack

STICKS = (1000, 0, 500, 1000)  # full forward, full yaw right
MAV_PARAM_TYPE_REAL32 = 9


def _set_feasibility(gcs: MavPeer, feasibility: Feasibility) -> None:
    code = next(c for c, f in FEASIBILITY_CODES.items() if f is feasibility)
    for _ in range(10):
        gcs.send(gcs.mav.param_set_encode(1, 191, b"ALLOC_FEAS", float(code),
                                          MAV_PARAM_TYPE_REAL32))
        echo = gcs.recv("PARAM_VALUE", 0.5, lambda m: m.param_id == "ALLOC_FEAS")
        if echo is not None:
            assert echo.param_value == code
            return
    raise AssertionError("no PARAM_VALUE echo for ALLOC_FEAS")


def _applied_direction(gcs: MavPeer, vehicle: Vehicle, tau_d: np.ndarray,
                       feasibility: Feasibility) -> tuple[np.ndarray, float]:
    """Fly the sticks until the daemon's scale is the new mode's, then the mean TAU_B."""
    want = Allocator(vehicle, feasibility, Distribution.MIN_NORM,
                     compensate_coupling=True).allocate(tau_d)
    deadline = gcs.now() + 10.0  # the daemon's telemetry comes at 10 Hz
    while True:
        flight = fly(gcs, vehicle.n_thrusters, STICKS, 1.0)
        if flight.named.get("ALLOC_SCL", -1.0) == pytest.approx(want.scale, abs=1e-3):
            break
        assert gcs.now() < deadline, f"ALLOC_SCL never became {want.scale:.4f}: " \
            f"{flight.named}"
    flight = fly(gcs, vehicle.n_thrusters, STICKS, 1.0)  # thruster lag settles (tau 0.05 s)
    last = flight.window(0.5)
    alloc = Allocator(vehicle)
    for s in last:  # the thrust never leaves its bounds, even saturated
        assert np.all(s.thrust_n <= alloc.f_max_n + 0.5)
        assert np.all(s.thrust_n >= alloc.f_min_n - 0.5)
    tau_b = np.mean([s.tau_b for s in last], axis=0)
    np.testing.assert_allclose(tau_b[[0, 5]], want.tau_achieved[[0, 5]], rtol=0.02)
    return tau_b, want.scale


def test_saturating_demand_keeps_its_direction(start_sim_stack, gcs_for,
                                               vehicle: Vehicle) -> None:
    stack: SimStack = start_sim_stack(lockstep=True, output_rate_hz=200.0)
    gcs = gcs_for(stack)
    arm(gcs)
    tau_d = demanded(stack, *STICKS)
    dofs = controlled_dofs(vehicle)
    exact = Allocator(vehicle, Feasibility.EXACT).allocate(tau_d)
    garus = Allocator(vehicle, Feasibility.GARUS).allocate(tau_d)
    assert not exact.feasible and exact.scale < 0.95  # beyond the attainable set
    assert abs(exact.scale - garus.scale) > 0.01  # so that the live switch is observable

    results = {}
    for feasibility in (Feasibility.EXACT, Feasibility.GARUS):
        _set_feasibility(gcs, feasibility)
        tau_b, scale = _applied_direction(gcs, vehicle, tau_d, feasibility)
        results[feasibility.value] = (angle_deg(tau_b, tau_d, dofs), scale)

    # the same sticks through an ArduSub-style clipped mix, same curve and geometry
    full_stick = np.asarray(load_service_config(stack.daemon_config_path).pilot.full_stick)
    clipped = ardusub_baseline(vehicle, Allocator(vehicle), tau_d, full_stick)
    ardusub_deg = angle_deg(clipped, tau_d, dofs)
    print(f"direction error: exact {results['exact'][0]:.3f} deg (scale "
          f"{results['exact'][1]:.3f}), garus {results['garus'][0]:.3f} deg (scale "
          f"{results['garus'][1]:.3f}), ArduSub-style clip {ardusub_deg:.2f} deg")
    for mode, (error_deg, _) in results.items():
        assert error_deg < 1.0, mode
        assert ardusub_deg > error_deg + 1.0, mode
