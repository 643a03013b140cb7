"""Sticks at a ground station → daemon → simulator: the vehicle moves the way physics says.

One stack on simulated time (`SimStack`: simulator and daemon in one event loop, lockstep
simulation paced by the daemon's 200 Hz output) for the whole module; each test first lets the
vehicle come to rest. Expected speeds come from the wrench the simulator reports (TAU_B) and
the sim config's damping, not from literals: at steady state D(nu) nu = tau - C(nu) nu - g(eta).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from allocator import Allocator, Vehicle
from demo.stack import StackOptions
from simulator import SimConfig
from tests.e2e.e2e_helpers import arm, demanded, fly, steady_velocity
from tests.support.procs import VEHICLE_FILE, MavPeer
from tests.support.simstack import SimStack

SETTLE_S = 10.0  # simulation seconds per manoeuvre: surge/heave settle in < 2 s, attitude ~5 s
REL_TOL = 0.03


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SimStack]:
    options = StackOptions(vehicle_path=VEHICLE_FILE, lockstep=True, output_rate_hz=200.0)
    with SimStack(options, tmp_path_factory.mktemp("motion")) as running:
        yield running


@pytest.fixture(scope="module")
def gcs(stack: SimStack, vehicle: Vehicle) -> Iterator[MavPeer]:
    with stack.peer(system=255, component=190, remote=stack.gcs_address) as peer:
        peer.send(peer.mav.heartbeat_encode(6, 8, 0, 0, 4))
        arm(peer)
        yield peer


@pytest.fixture(autouse=True)
def at_rest(gcs: MavPeer, vehicle: Vehicle) -> None:
    fly(gcs, vehicle.n_thrusters, (0, 0, 500, 0), 4.0)


def _mean(states: list, attr: str, index: int) -> float:
    return float(np.mean([getattr(s, attr)[index] for s in states]))


def _check_translation(gcs: MavPeer, stack: SimStack, vehicle: Vehicle,
                       sim_config: SimConfig, sticks: tuple[int, int, int, int],
                       axis: int) -> float:
    """Fly `sticks`; check it accelerates along `axis` and settles at the balance speed."""
    tau_d = demanded(stack, *sticks)
    want = Allocator(vehicle, compensate_coupling=True).allocate(tau_d)
    assert want.feasible and abs(tau_d[axis]) > 1.0
    flight = fly(gcs, vehicle.n_thrusters, sticks, SETTLE_S)
    last = flight.window(1.0)
    # the simulator applies what the daemon allocated for these sticks
    np.testing.assert_allclose(last[-1].tau_b[axis], want.tau_achieved[axis], rtol=0.02)
    np.testing.assert_allclose(last[-1].thrust_n, want.thrust_n, atol=0.5)
    sign = np.sign(tau_d[axis])
    early = [s for s in flight.states if s.t_s - flight.states[0].t_s < 0.3]
    speed = _mean(last, "nu", axis)
    assert sign * speed > sign * _mean(early, "nu", axis) + 0.02  # it accelerated that way
    expected = float(np.mean([steady_velocity(sim_config, s, axis) for s in last]))
    print(f"axis {axis}: TAU_B {last[-1].tau_b[axis]:+.2f}, speed {speed:+.4f} m/s, "
          f"balance {expected:+.4f} m/s")
    assert speed == pytest.approx(expected, rel=REL_TOL)
    return speed


def test_forward_stick_settles_at_the_damping_speed(
    gcs: MavPeer, stack: SimStack, vehicle: Vehicle, sim_config: SimConfig
) -> None:
    u = _check_translation(gcs, stack, vehicle, sim_config, (400, 0, 500, 0), axis=0)
    assert u > 0.05


def test_heave_up_stick_rises(
    gcs: MavPeer, stack: SimStack, vehicle: Vehicle, sim_config: SimConfig
) -> None:
    w = _check_translation(gcs, stack, vehicle, sim_config, (0, 0, 750, 0), axis=2)
    assert w < -0.05  # z is down: rising is negative w


def test_sway_right_stick_moves_to_starboard(
    gcs: MavPeer, stack: SimStack, vehicle: Vehicle, sim_config: SimConfig
) -> None:
    v = _check_translation(gcs, stack, vehicle, sim_config, (0, 400, 500, 0), axis=1)
    assert v > 0.02


@pytest.mark.parametrize("r_stick", [150, -150])
def test_yaw_stick_turns_the_right_way(
    gcs: MavPeer, stack: SimStack, vehicle: Vehicle, sim_config: SimConfig, r_stick: int
) -> None:
    tau_d = demanded(stack, r=r_stick)
    assert np.sign(tau_d[5]) == np.sign(r_stick)  # r > 0 is nose to starboard, +N
    flight = fly(gcs, vehicle.n_thrusters, (0, 0, 500, r_stick), 6.0)
    last = flight.window(1.0)
    rate = _mean(last, "nu", 5)
    assert np.sign(rate) == np.sign(r_stick) and abs(rate) > 0.2
    heading = np.unwrap([s.eta[5] for s in flight.states])
    assert np.sign(heading[-1] - heading[0]) == np.sign(r_stick)
    expected = float(np.mean([steady_velocity(sim_config, s, 5) for s in last]))
    print(f"yaw stick {r_stick}: rate {rate:+.3f} rad/s, balance {expected:+.3f} rad/s")
    assert rate == pytest.approx(expected, rel=0.05)
