"""Collection order for the whole suite: the long real-process folders first.

`make test` spreads the suite over pytest-xdist workers, which take tests in collection order.
The long flights of real processes (robustness, end-to-end, integration, the autopilot set-up,
the vehicle's page) start at once and the short unit and property tests fill in around them,
instead of one worker still running a 30 s flight when the others are done. The order within a
folder is kept (a module's tests stay together, its module fixtures built once).
"""

from __future__ import annotations

import pytest

_LONG_FIRST = ("tests/robustness/", "tests/e2e/", "tests/integration/", "tests/autopilot/",
               "tests/web/", "tests/assist/")


def _rank(item: pytest.Item) -> int:
    for rank, prefix in enumerate(_LONG_FIRST):
        if item.nodeid.startswith(prefix):
            return rank
    return len(_LONG_FIRST)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    items.sort(key=_rank)  # stable: the order inside a folder stays
