"""Fixtures for the end-to-end tests: simulator and daemon, a ground-station peer.

`start_stack` starts processes with `demo.stack.LoopbackStack` (the same launcher `rovalloc
demo` uses), on real time over UDP; `start_sim_stack` builds the same stack in this process on
simulated time (`tests.support.simstack.SimStack`: one event loop, an in-memory network). The
ground station is a plain pymavlink peer of either (`gcs_for`, `sim_peer_for`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from allocator import Vehicle, load_vehicle
from demo.stack import DEFAULT_SIM_CONFIG, LoopbackStack, StackOptions
from simulator import SimConfig, load_sim_config
from tests.support.procs import VEHICLE_FILE, MavPeer
from tests.support.simstack import SimStack

StackFactory = Callable[..., LoopbackStack]
SimStackFactory = Callable[..., SimStack]


@pytest.fixture(scope="session")
def vehicle() -> Vehicle:
    return load_vehicle(VEHICLE_FILE)


@pytest.fixture(scope="session")
def sim_config() -> SimConfig:
    """The shipped simulation config, with the vehicle the daemon allocates for."""
    return load_sim_config(DEFAULT_SIM_CONFIG)


def _start(work_dir: Path, **options: Any) -> LoopbackStack:
    options.setdefault("vehicle_path", VEHICLE_FILE)
    stack = LoopbackStack(StackOptions(**options), work_dir)
    return stack.start()


@pytest.fixture
def start_stack(tmp_path: Path) -> Iterator[StackFactory]:
    """Factory: start_stack(**StackOptions fields) -> a running stack; all stopped at teardown."""
    started: list[LoopbackStack] = []

    def _make(**options: Any) -> LoopbackStack:
        stack = _start(tmp_path / f"stack{len(started)}", **options)
        started.append(stack)
        return stack

    yield _make
    for stack in started:
        stack.stop()


@pytest.fixture
def start_sim_stack(tmp_path: Path) -> Iterator[SimStackFactory]:
    """Factory: start_sim_stack(**StackOptions fields) -> a started stack on simulated time;
    all stopped at teardown."""
    started: list[SimStack] = []

    def _make(**options: Any) -> SimStack:
        options.setdefault("vehicle_path", VEHICLE_FILE)
        stack = SimStack(StackOptions(**options), tmp_path / f"sim{len(started)}")
        started.append(stack)
        return stack.start()

    yield _make
    for stack in started:
        stack.stop()


def _peer(stack: LoopbackStack | SimStack, component: int,
          remote: tuple[str, int]) -> MavPeer:
    if isinstance(stack, SimStack):
        return stack.peer(system=255, component=component, remote=remote)
    return MavPeer(system=255, component=component, remote=remote)


@pytest.fixture
def gcs_for() -> Iterator[Callable[[LoopbackStack | SimStack], MavPeer]]:
    """Factory: a ground-station peer (system 255) of a stack's daemon that said hello."""
    peers: list[MavPeer] = []

    def _make(stack: LoopbackStack | SimStack) -> MavPeer:
        peer = _peer(stack, 190, stack.gcs_address)
        peers.append(peer)
        peer.send(peer.mav.heartbeat_encode(6, 8, 0, 0, 4))  # MAV_TYPE_GCS, AUTOPILOT_INVALID
        return peer

    yield _make
    for peer in peers:
        peer.close()


@pytest.fixture
def sim_peer_for() -> Iterator[Callable[[LoopbackStack | SimStack], MavPeer]]:
    """Factory: a direct peer of a stack's simulator (it replies to whoever said hello)."""
    peers: list[MavPeer] = []

    def _make(stack: LoopbackStack | SimStack) -> MavPeer:
        peer = _peer(stack, 25, stack.sim_address)
        peers.append(peer)
        peer.send(peer.mav.heartbeat_encode(6, 8, 0, 0, 4))
        return peer

    yield _make
    for peer in peers:
        peer.close()
