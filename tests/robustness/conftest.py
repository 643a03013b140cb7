"""Fixtures for the robustness suite: the real daemon process under hostile input and faults."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from allocator import Vehicle, load_vehicle
from tests.integration.procs import VEHICLE_FILE, DaemonProcess, MavPeer, start_daemon


@pytest.fixture(scope="session")
def vehicle() -> Vehicle:
    return load_vehicle(VEHICLE_FILE)


@pytest.fixture
def autopilot() -> Iterator[MavPeer]:
    """A pymavlink autopilot peer (system 1, component 1) the daemon sends its output to."""
    with MavPeer(system=1, component=1) as peer:
        yield peer


@pytest.fixture
def start(tmp_path: Path, autopilot: MavPeer) -> Iterator[Callable[..., DaemonProcess]]:
    """Factory: start(config=..., extra_args=...) -> DaemonProcess; all stopped at teardown."""
    started: list[DaemonProcess] = []

    def _start(config: dict[str, Any] | None = None, **kwargs: Any) -> DaemonProcess:
        daemon = start_daemon(tmp_path, autopilot_port=autopilot.port, config=config, **kwargs)
        started.append(daemon)
        return daemon

    yield _start
    for daemon in started:
        daemon.stop()
