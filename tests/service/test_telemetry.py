"""Allocation telemetry: every subsystem's scale as a NAMED_VALUE_FLOAT, decoded by pymavlink."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from allocator import Allocator, DirectionPolicy, load_vehicle
from service.daemon.telemetry import subsystem_scale_names, telemetry_messages

REPO = Path(__file__).resolve().parents[2]
STANDARD = load_vehicle(REPO / "config" / "bluerov2.yaml")


def _decoded(messages: list[object]) -> dict[str, float]:
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=191)
    parser = mavlink2.MAVLink(None)
    out: dict[str, float] = {}
    for msg in messages:
        for got in parser.parse_buffer(msg.pack(mav)) or []:  # type: ignore[attr-defined]
            if got.get_type() == "NAMED_VALUE_FLOAT":
                out[got.name] = got.value
    return out


def test_names_fit_the_field_and_follow_the_subsystems() -> None:
    assert subsystem_scale_names(STANDARD) == ("ALLOC_SC_H", "ALLOC_SC_V")
    heavy = load_vehicle(REPO / "config" / "bluerov2_heavy.yaml")
    assert subsystem_scale_names(heavy) == ("ALLOC_SC_A",)
    same_letter = dataclasses.replace(STANDARD, subsystems=tuple(
        dataclasses.replace(s, name=f"h{k}") for k, s in enumerate(STANDARD.subsystems)))
    assert subsystem_scale_names(same_letter) == ("ALLOC_SC_1", "ALLOC_SC_2")
    assert all(len(n) <= 10 for n in subsystem_scale_names(same_letter))


@pytest.mark.parametrize("policy", list(DirectionPolicy))
def test_each_subsystem_scale_is_sent_not_only_the_smallest(policy: DirectionPolicy) -> None:
    alloc = Allocator(STANDARD, compensate_coupling=True, direction_policy=policy)
    result = alloc.allocate([100.0, 100.0, 0.0, 0.0, 0.0, 0.0])
    values = _decoded(telemetry_messages(result, subsystem_scale_names(STANDARD), uptime_s=1.0))
    h, v = result.subsystem_scales
    assert values["ALLOC_SCL"] == pytest.approx(min(h, v), abs=1e-6)
    assert values["ALLOC_SC_H"] == pytest.approx(h, abs=1e-6) and h < 0.7
    assert values["ALLOC_SC_V"] == pytest.approx(v, abs=1e-6)
    assert v == (1.0 if policy is DirectionPolicy.PER_SUBSYSTEM else h)
    assert "SAT_CNT" in values
    # names are opt-in
    assert "ALLOC_SC_H" not in _decoded(telemetry_messages(result, uptime_s=1.0))
