"""docs/config-reference.md is what the configuration's declarations say today."""

from __future__ import annotations

from pathlib import Path

from service.config.reference import config_reference

REPO = Path(__file__).resolve().parents[2]


def test_committed_reference_is_fresh() -> None:
    committed = (REPO / "docs" / "config-reference.md").read_text(encoding="utf-8")
    assert committed == config_reference(), "run `make config-reference` and commit the result"


def test_reference_carries_declared_bounds_and_defaults() -> None:
    text = config_reference()
    # the seeded key shows its parameter's range, not a bound of its own
    assert "| `timeout_s` | number | `1.0` | [0.1, 3] |" in text
    assert "| `port` | integer | `1883` | [1, 65535] |" in text
    assert "| `vehicle` | path | required |" in text
    assert "`source`" not in text  # filled in by the loader, not a key of the file
