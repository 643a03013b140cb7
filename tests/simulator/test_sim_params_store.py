"""The parameter store: ArduPilot's typed conversion, index order, absent and boot-time values."""

from __future__ import annotations

import math

import pytest

from simulator.base.params import (
    ParamError,
    ParamSpec,
    ParamStore,
    ParamType,
    convert_value,
    parse_param_assignment,
)


@pytest.mark.parametrize(
    ("value", "ptype", "stored"),
    [
        (59.0, ParamType.INT16, 59.0),
        (58.996, ParamType.INT16, 59.0),  # +0.01 before truncating: a float's 59 stays 59
        (58.98, ParamType.INT16, 58.0),
        (-2.995, ParamType.INT8, -3.0),  # away from zero for negatives
        (300.0, ParamType.INT8, 127.0),  # constrained to the type's range
        (-1e6, ParamType.INT16, -32768.0),
        (3e9, ParamType.INT32, 2147483647.0),
        (0.1, ParamType.REAL32, 0.10000000149011612),  # float32
        (math.nan, ParamType.REAL32, None),
        (math.inf, ParamType.INT16, None),
    ],
)
def test_values_are_stored_as_ardupilot_converts_them(
    value: float, ptype: ParamType, stored: float | None
) -> None:
    assert convert_value(value, ptype) == stored


def _store() -> ParamStore:
    return ParamStore(
        [ParamSpec("A_INT", ParamType.INT8, 1), ParamSpec("B_BOOT", ParamType.INT8, 0, True),
         ParamSpec("C_FLOAT", ParamType.REAL32, 2.5), ParamSpec("D_LATER", ParamType.REAL32, 7)],
        absent=["D_LATER"])


def test_index_order_and_absent_parameters() -> None:
    store = _store()
    assert store.names == ("A_INT", "B_BOOT", "C_FLOAT") and store.count == 3
    assert store.index_of("C_FLOAT") == 2 and store.at(3) is None
    assert "D_LATER" not in store and store.knows("D_LATER")
    assert store.set("D_LATER", 9) is None  # absent: the protocol cannot set it
    store.preset("D_LATER", 9)  # but configuration can, for when it appears
    store.show(["D_LATER"])
    assert store.names[-1] == "D_LATER" and store.get("D_LATER") == 9.0
    store.hide(["D_LATER"])
    store.show(["D_LATER"])
    assert store.get("D_LATER") == 9.0  # the value survived being absent


def test_boot_time_parameters_take_effect_at_boot() -> None:
    store = _store()
    assert store.set("B_BOOT", 1) == 1.0
    assert store.get("B_BOOT") == 1.0 and store.in_force("B_BOOT") == 0.0
    assert store.pending_reboot() == ["B_BOOT"]
    store.boot()
    assert store.in_force("B_BOOT") == 1.0 and store.pending_reboot() == []
    store.set("A_INT", 5)
    assert store.in_force("A_INT") == 5.0  # not a boot-time parameter: at once


def test_the_in_force_view_follows_sets_presets_and_boots() -> None:
    store = _store()
    view = store.in_force_values
    store.set("B_BOOT", 1)
    store.preset("A_INT", 7)
    assert view["B_BOOT"] == 0.0 and view["A_INT"] == 7.0
    store.boot()
    assert view["B_BOOT"] == 1.0
    assert dict(view) == {name: store.in_force(name) for name in view}
    with pytest.raises(TypeError):
        view["A_INT"] = 3.0  # type: ignore[index]


def test_bad_declarations_and_presets_are_refused() -> None:
    with pytest.raises(ParamError, match=r"1\.\.16"):
        ParamSpec("SEVENTEEN_CHARS_X", ParamType.INT8, 0)
    with pytest.raises(ParamError, match="twice"):
        ParamStore([ParamSpec("X", ParamType.INT8, 0), ParamSpec("X", ParamType.INT8, 0)])
    store = _store()
    with pytest.raises(ParamError, match="unknown parameter 'NOPE'"):
        store.preset("NOPE", 1)
    with pytest.raises(ParamError, match="finite"):
        store.preset("A_INT", math.nan)


@pytest.mark.parametrize(
    ("text", "parsed"),
    [("MAV_GCS_SYSID=1", ("MAV_GCS_SYSID", 1.0)), (" RC_OVERRIDE_TIME = -1 ",
                                                     ("RC_OVERRIDE_TIME", -1.0))],
)
def test_assignments_parse(text: str, parsed: tuple[str, float]) -> None:
    assert parse_param_assignment(text) == parsed


@pytest.mark.parametrize("text", ["MAV_GCS_SYSID", "=1", "X=abc", "X=nan", "A" * 17 + "=1"])
def test_bad_assignments_are_refused(text: str) -> None:
    with pytest.raises(ParamError):
        parse_param_assignment(text)
