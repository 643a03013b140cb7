"""Thrust that follows the battery, end to end: simulator at 13 V and 16.5 V, and draining.

On simulated time (`start_sim_stack`: daemon, simulated ArduSub and ground station in one event
loop on the simulation's clock), so the battery drains, the daemon's filter settles and its
rebuilds happen on one clock, the simulation's.

What the vehicle achieves is judged from what the autopilot outputs: each thruster output of
SERVO_OUTPUT_RAW decoded to thrust with the T200 table at the simulator's TRUE voltage, then to a
wrench with the vehicle's B matrix (the test's own arithmetic, not the simulator's TAU_B). It must
be within 2 % of the feasible wrench the allocator gives for the demand at that voltage. For
contrast, the same daemon with ``BATT_FOLLOW`` 0 (the curve at ``SUPPLY_V`` = 16 V) misses it by
far more at 13 V. A battery that drains during a run triggers rebuilds (the voltage in use steps
down, the attainable set shrinks: ``ALLOC_SCL`` falls) and the thrust never leaves its bounds.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from allocator import Vehicle
from demo.stack import DEFAULT_SIM_CONFIG
from tests.e2e.e2e_helpers import Flight, arm, demanded, fly
from tests.support.procs import MavPeer, expected_allocation
from tests.support.simstack import SimStack

FEASIBLE = (600, 0, 800, 300)  # forward, up, yaw right: feasible at 13 V and at 16.5 V
BEYOND_13V = (900, 0, 500, 400)  # feasible at 16.8 V, not at 13 V (the attainable set shrinks)
MAV_PARAM_TYPE_REAL32 = 9
SUPPLY_V = 16.0  # the vehicle file's, the fixed daemon's curve
# ArduSub's pilot-input failsafe (FS_PILOT_TIMEOUT 3 s, then a disarm with FS_PILOT_INPUT 2)
# would disarm while a test looks at the status between two flights: warn only, as an ArduSub
# can be set up. Telemetry at 10 Hz: one SERVO_OUTPUT_RAW per 100 ms period.
STACK: dict[str, Any] = {"output_rate_hz": 50.0, "sim_telemetry_rate_hz": 10.0,
                         "sim_params": {"FS_PILOT_INPUT": 1}, "log_level": "INFO"}


def sim_config_file(tmp_path: Path, **battery: float) -> Path:
    """The shipped simulation config with a ``battery:`` section."""
    raw = yaml.safe_load(DEFAULT_SIM_CONFIG.read_text())
    raw["vehicle"] = str(DEFAULT_SIM_CONFIG.parent / raw["vehicle"])
    raw["battery"] = dict(battery)
    path = tmp_path / f"sim-{len(list(tmp_path.glob('sim-*.yaml')))}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def output_pwm(vehicle: Vehicle, servo: Any) -> list[int]:
    """The thruster outputs of one SERVO_OUTPUT_RAW (µs), in vehicle order."""
    return [int(getattr(servo, f"servo{t.channel}_raw")) for t in vehicle.thrusters]


def output_thrust(vehicle: Vehicle, servo: Any, true_v: float) -> np.ndarray:
    """Thrust per thruster (N, along d_b) of one SERVO_OUTPUT_RAW's outputs at the true voltage
    (a reversed thruster pushes along d_b with the curve's other side)."""
    pwm = np.array(output_pwm(vehicle, servo), dtype=float)
    thrust = vehicle.curve_table.thrust_from_pwm(pwm, true_v)
    return np.where([t.reversed for t in vehicle.thrusters], -thrust, thrust)


def output_wrench(vehicle: Vehicle, servo: Any, true_v: float) -> np.ndarray:
    """B f of one SERVO_OUTPUT_RAW at the true voltage."""
    return np.asarray(vehicle.B @ output_thrust(vehicle, servo, true_v), dtype=float)


def servo_msgs(flight: Flight, last: int) -> list[Any]:
    msgs = [m for m in flight.other if m.get_type() == "SERVO_OUTPUT_RAW"]
    assert len(msgs) >= last, f"only {len(msgs)} SERVO_OUTPUT_RAW"
    return msgs[-last:]


def wait_supply(stack: SimStack, source: str, voltage_v: float | None = None,
                timeout_s: float = 20.0) -> dict[str, Any]:
    """The status's ``supply`` once it has `source` (and `voltage_v`, ±0.05 V)."""
    def reached() -> bool:
        supply = stack.status().get("supply") or {}
        return supply.get("source") == source and (
            voltage_v is None or abs(supply["voltage_v"] - voltage_v) <= 0.05 + 1e-9)
    assert stack.run_until(reached, timeout_s), f"supply never became {source} {voltage_v}: " \
        f"{stack.status().get('supply')}"
    supply: dict[str, Any] = stack.status()["supply"]
    return supply


def armed_when_passed(stack: SimStack, gcs: MavPeer, timeout_s: float = 20.0) -> None:
    """Arm once the daemon's preflight has passed."""
    assert stack.run_until(
        lambda: stack.status().get("preflight", {}).get("state") == "passed", timeout_s), \
        stack.status().get("preflight")
    arm(gcs)


def set_param(gcs: MavPeer, name: str, value: float) -> None:
    for _ in range(10):
        gcs.send(gcs.mav.param_set_encode(1, 191, name.encode(), value, MAV_PARAM_TYPE_REAL32))
        echo = gcs.recv("PARAM_VALUE", 0.5, lambda m: m.param_id == name)
        if echo is not None:
            assert echo.param_value == value
            return
    raise AssertionError(f"no PARAM_VALUE echo for {name}")


def wrench_error(stack: SimStack, gcs: MavPeer, vehicle: Vehicle, true_v: float,
                 curve_v: float) -> float:
    """Fly FEASIBLE; |achieved − feasible| / |feasible| over the last 0.5 s of outputs, for a
    daemon reading the curve at `curve_v` on a battery at `true_v`."""
    tau_d = list(demanded(stack, *FEASIBLE))
    want = expected_allocation(vehicle, tau_d, supply_voltage_v=true_v)
    assert want.feasible
    # the PWM a daemon at `curve_v` commands: what came back must be it, not older outputs (a
    # busy host delays what the daemon forwards; a stale window is flown again)
    commanded = expected_allocation(vehicle, tau_d, supply_voltage_v=curve_v).pwm_us
    for _ in range(10):
        window = servo_msgs(fly(gcs, vehicle.n_thrusters, FEASIBLE, 2.0), 12)
        if all(np.max(np.abs(np.subtract(output_pwm(vehicle, m), commanded))) <= 1
               for m in window):
            break
    else:
        raise AssertionError(f"outputs {output_pwm(vehicle, window[-1])} never {commanded}")
    achieved = np.mean([output_wrench(vehicle, m, true_v) for m in window], axis=0)
    target = want.tau_achieved
    return float(np.linalg.norm(achieved - target) / np.linalg.norm(target))


def test_following_meets_the_demand_at_13_and_16_5_v(
        start_sim_stack: Any, gcs_for: Any, vehicle: Vehicle, tmp_path: Path) -> None:
    errors: dict[tuple[float, str], float] = {}
    for true_v in (13.0, 16.5):
        stack = start_sim_stack(**STACK,
                                sim_config_path=sim_config_file(tmp_path, start_v=true_v))
        gcs = gcs_for(stack)
        armed_when_passed(stack, gcs)
        supply = wait_supply(stack, "telemetry", true_v)
        assert supply["measured_v"] == pytest.approx(true_v, abs=0.01)
        errors[true_v, "follow"] = wrench_error(stack, gcs, vehicle, true_v, true_v)
        flight = fly(gcs, vehicle.n_thrusters, FEASIBLE, 0.5)
        assert flight.named["BATT_V"] == pytest.approx(true_v)
        assert flight.named["BATT_SRC"] == 1.0  # telemetry
        # the contrast: the same daemon, the curve at SUPPLY_V (BATT_FOLLOW 0, set live)
        set_param(gcs, "BATT_FOLLOW", 0.0)
        wait_supply(stack, "config", SUPPLY_V)
        errors[true_v, "fixed"] = wrench_error(stack, gcs, vehicle, true_v, SUPPLY_V)
        assert stack.status()["allocator"]["supply_voltage_v"] == SUPPLY_V
        stack.stop()
    print("achieved-wrench error vs the feasible demand:",
          {f"{v:g} V {m}": f"{100 * e:.2f} %" for (v, m), e in errors.items()})
    assert errors[13.0, "follow"] <= 0.02
    assert errors[16.5, "follow"] <= 0.02
    assert errors[13.0, "fixed"] >= 0.15  # PWM for 16 V on a 13 V battery: ~20 % short
    assert errors[13.0, "fixed"] > 8 * errors[13.0, "follow"]


def test_a_draining_battery_rebuilds_and_thrust_stays_in_bounds(
        start_sim_stack: Any, gcs_for: Any, vehicle: Vehicle, tmp_path: Path) -> None:
    start_v, end_v, drain_s = 16.8, 13.0, 120.0  # simulation time
    # the daemon's battery filter at its default time constant (2 s), on the simulation's clock
    stack = start_sim_stack(**STACK, sim_config_path=sim_config_file(
        tmp_path, start_v=start_v, end_v=end_v, drain_s=drain_s))
    gcs = gcs_for(stack)
    wait_supply(stack, "telemetry")
    armed_when_passed(stack, gcs)
    flight = fly(gcs, vehicle.n_thrusters, BEYOND_13V, drain_s, timeout_s=drain_s + 30.0)
    flight_end = fly(gcs, vehicle.n_thrusters, BEYOND_13V, 2.0)
    status = stack.status()
    supply = status["supply"]
    assert supply["source"] == "telemetry" and supply["voltage_v"] == pytest.approx(end_v, abs=0.2)
    # 3.8 V in steps of about BATT_THRESH (0.2 V), each one a rebuild
    assert status["daemon"]["rebuilds"] >= 12 and status["daemon"]["rebuild_failures"] == 0
    assert supply["voltage_changes"] >= 12 and supply["implausible"] == supply["jumps"] == 0
    # the attainable set shrank with the voltage: the same sticks are scaled at the end
    tau_d = list(demanded(stack, *BEYOND_13V))
    want_end = expected_allocation(vehicle, tau_d, supply_voltage_v=end_v)
    assert expected_allocation(vehicle, tau_d, supply_voltage_v=start_v).feasible
    assert want_end.scale < 0.95
    assert flight_end.named["ALLOC_SCL"] == pytest.approx(want_end.scale, abs=0.02)
    servos = [m for m in flight.other if m.get_type() == "SERVO_OUTPUT_RAW"]
    assert len(servos) > 0.5 * drain_s * 10  # most output periods (a busy host drops some)
    f_max = np.array([t.f_max_n for t in vehicle.thrusters])
    f_min = np.array([t.f_min_n for t in vehicle.thrusters])
    t0_s = servos[0].time_usec * 1e-6
    worst = 0.0
    for k, msg in enumerate(servos):
        t_s = msg.time_usec * 1e-6
        true_v = start_v + (end_v - start_v) * min(t_s, drain_s) / drain_s
        thrust = output_thrust(vehicle, msg, true_v)
        assert np.all(thrust <= f_max + 1e-9) and np.all(thrust >= f_min - 1e-9), (t_s, thrust)
        if k % 20 == 0 and t_s > t0_s + 1.0:  # every 2 s, once the thrusters have spun up
            want = expected_allocation(vehicle, tau_d, supply_voltage_v=true_v).tau_achieved
            error = float(np.linalg.norm(output_wrench(vehicle, msg, true_v) - want)
                          / np.linalg.norm(want))
            worst = max(worst, error)
    print(f"draining {start_v:g} -> {end_v:g} V: worst wrench error {100 * worst:.2f} %, "
          f"{status['daemon']['rebuilds']} rebuilds")
    assert worst <= 0.05
