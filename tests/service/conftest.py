"""Fixtures of the in-process daemon suites on simulated time (see tests/support/sim_daemon.py)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support.sim_daemon import SimDaemon


@pytest.fixture
def sim(tmp_path: Path) -> Iterator[SimDaemon]:
    """An unstarted `SimDaemon` (`sim.start(config)`), stopped at teardown."""
    with SimDaemon(tmp_path) as harness:
        yield harness
