"""Fixtures for the end-to-end tests: simulator and daemon processes, a ground-station peer.

The processes are started by `demo.stack.LoopbackStack` (the same launcher
`rovalloc demo` uses); the ground station is a plain pymavlink peer in the test process.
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

StackFactory = Callable[..., LoopbackStack]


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
def gcs_for() -> Iterator[Callable[[LoopbackStack], MavPeer]]:
    """Factory: a ground-station peer (system 255) of a stack's daemon that said hello."""
    peers: list[MavPeer] = []

    def _make(stack: LoopbackStack) -> MavPeer:
        peer = MavPeer(system=255, component=190, remote=stack.gcs_address)
        peers.append(peer)
        peer.send(peer.mav.heartbeat_encode(6, 8, 0, 0, 4))  # MAV_TYPE_GCS, AUTOPILOT_INVALID
        return peer

    yield _make
    for peer in peers:
        peer.close()


@pytest.fixture
def sim_peer_for() -> Iterator[Callable[[LoopbackStack], MavPeer]]:
    """Factory: a direct peer of a stack's simulator (it replies to whoever said hello)."""
    peers: list[MavPeer] = []

    def _make(stack: LoopbackStack) -> MavPeer:
        peer = MavPeer(system=255, component=25, remote=stack.sim_address)
        peers.append(peer)
        peer.send(peer.mav.heartbeat_encode(6, 8, 0, 0, 4))
        return peer

    yield _make
    for peer in peers:
        peer.close()
