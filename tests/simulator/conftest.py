"""Shared fixtures for the simulator tests."""

from __future__ import annotations

import asyncio
import dataclasses
from collections.abc import AsyncIterator, Iterator
from typing import Any

import pytest

from allocator import Vehicle
from simulator.autopilot import AutopilotOptions, SimAutopilot
from simulator.config import SimConfig, load_sim_config
from simulator.dynamics import BodyParameters
from tests.simulator.sim_helpers import REPO, SIM_FILE, GcsPeer

# von Benzon et al. 2022, Table A1 (BlueROV2 Heavy), as in config/sim_bluerov2.yaml; the volume is
# set for exact neutral buoyancy so that rest is an equilibrium.
BODY = BodyParameters(
    mass_kg=13.5,
    volume_m3=13.5 / 1000.0,
    rho_kg_m3=1000.0,
    g_m_s2=9.82,
    r_g_b_m=(0.0, 0.0, 0.0),
    r_b_b_m=(0.0, 0.0, -0.01),
    inertia_cg_kg_m2=(0.26, 0.23, 0.37),
    added_mass=(6.36, 7.12, 18.68, 0.189, 0.135, 0.222),
    damping_linear=(13.7, 0.0, 33.0, 0.0, 0.8, 0.0),
    damping_quadratic=(141.0, 217.0, 190.0, 1.19, 0.47, 1.5),
)


@pytest.fixture
def body() -> BodyParameters:
    """Neutrally buoyant BlueROV2 parameters with CB 1 cm above CG."""
    return BODY


@pytest.fixture
def body_offset_cg() -> BodyParameters:
    """Same vehicle with an off-centre CG (couples surge, pitch and roll)."""
    return dataclasses.replace(BODY, r_g_b_m=(0.01, -0.005, 0.02), r_b_b_m=(0.0, 0.0, -0.03))


VEHICLE_FILE = REPO / "config" / "bluerov2.yaml"


@pytest.fixture(scope="session")
def sim_config() -> SimConfig:
    """The shipped simulation config (and through it the shipped vehicle)."""
    return load_sim_config(SIM_FILE)


@pytest.fixture(scope="session")
def vehicle(sim_config: SimConfig) -> Vehicle:
    """The shipped standard BlueROV2."""
    return sim_config.vehicle


@pytest.fixture
async def start_sim(sim_config: SimConfig) -> AsyncIterator[Any]:
    """Factory: a running SimAutopilot on 127.0.0.1 (free port) and a GcsPeer talking to it."""
    running: list[tuple[SimAutopilot, asyncio.Event, asyncio.Task[None], GcsPeer]] = []

    async def make(**options: Any) -> tuple[SimAutopilot, GcsPeer]:
        config = options.pop("config", sim_config)
        autopilot = await SimAutopilot.open(
            config, AutopilotOptions(listen="udpin:127.0.0.1:0", **options)
        )
        stop = asyncio.Event()
        task = asyncio.create_task(autopilot.run(stop), name="test-sim")
        peer = GcsPeer(autopilot.local_address)
        running.append((autopilot, stop, task, peer))
        peer.hello()
        return autopilot, peer

    yield make
    for autopilot, stop, task, peer in running:
        stop.set()
        await asyncio.wait_for(task, 5.0)
        autopilot.close()
        peer.close()


@pytest.fixture
def peer_for() -> Iterator[Any]:
    """Factory: another pymavlink peer of a running simulator, with its own ids (said hello)."""
    peers: list[GcsPeer] = []

    def make(sim: SimAutopilot, system: int, component: int = 190) -> GcsPeer:
        peer = GcsPeer(sim.local_address, src_system=system, src_component=component)
        peers.append(peer)
        peer.hello()
        return peer

    yield make
    for peer in peers:
        peer.close()
