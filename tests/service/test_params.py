"""ParameterRegistry: declarations, validation, observers (persistence: test_params_file.py)."""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from service.params.registry import ParameterRegistry, ParamSpec, SetResult
from tests.service.param_specs import registry


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"name": "A_NAME_LONGER_THAN_16"}, "1..16"),
        ({"name": ""}, "1..16"),
        ({"name": "HAS SPACE"}, "printable"),
        ({"name": "_HIDDEN"}, "printable"),
        ({"default": 2.0}, "out of range"),
        ({"min_value": 2.0, "default": 2.0, "max_value": 1.0}, "min_value"),
        ({"max_value": math.inf}, "finite"),
        ({"default": "0.5"}, "number"),
        ({"integer": True, "default": 0.5}, "whole"),
        ({"choices": {}}, "choices"),
    ],
)
def test_param_spec_refuses_bad_declarations(kwargs: dict[str, object], fragment: str) -> None:
    fields: dict[str, object] = {
        "name": "P",
        "default": 0.5,
        "min_value": 0.0,
        "max_value": 1.0,
        "description": "d",
    }
    fields.update(kwargs)
    with pytest.raises(ValueError, match=fragment):
        ParamSpec(**fields)  # type: ignore[arg-type]


def test_choices_imply_integer_and_are_read_only() -> None:
    spec = ParamSpec("MODE", 1, 0, 2, "m", choices={0: "a", 1: "b", 2: "c"})
    assert spec.integer is True
    assert spec.default == 1.0 and isinstance(spec.default, float)
    with pytest.raises(TypeError):
        spec.choices[3] = "d"  # type: ignore[index]
    hash(spec)  # usable as a dict key despite the mapping field


def test_duplicate_names_are_refused() -> None:
    spec = ParamSpec("GAIN", 0.5, 0.0, 1.0, "g")
    with pytest.raises(ValueError, match="duplicate"):
        ParameterRegistry([spec, spec], None)


# -- reading and setting -------------------------------------------------------------------


def test_defaults_names_and_snapshot() -> None:
    reg = registry()
    assert reg.names() == ["GAIN", "LIMIT_N", "COUNT", "MODE", "MAX_SMALL"]
    assert reg.get("LIMIT_N") == 40.0
    assert reg.snapshot() == {
        "GAIN": 0.5,
        "LIMIT_N": 40.0,
        "COUNT": 3.0,
        "MODE": 1.0,
        "MAX_SMALL": 0.1,
    }
    assert reg.spec("COUNT").integer
    assert "GAIN" in reg and "NOPE" not in reg
    snap = reg.snapshot()
    snap["GAIN"] = 9.0
    assert reg.get("GAIN") == 0.5  # a copy


def test_accepted_values() -> None:
    reg = registry()
    assert reg.set("GAIN", 0.25) == SetResult("GAIN", True, 0.25, None)
    assert reg.set("COUNT", 7).value == 7.0
    assert reg.set("COUNT", 8.0).ok  # a float holding a whole number (what MAVLink sends)
    assert reg.set("MODE", np.float32(2.0)).ok
    assert reg.set("LIMIT_N", np.int64(100)).ok
    assert reg.snapshot() == {
        "GAIN": 0.25,
        "LIMIT_N": 100.0,
        "COUNT": 8.0,
        "MODE": 2.0,
        "MAX_SMALL": 0.1,
    }


@pytest.mark.parametrize(
    ("name", "value", "fragment"),
    [
        ("GAIN", math.nan, "finite"),
        ("GAIN", math.inf, "finite"),
        ("GAIN", -math.inf, "finite"),
        ("GAIN", "0.3", "number"),
        ("GAIN", True, "number"),
        ("GAIN", None, "number"),
        ("GAIN", [0.3], "number"),
        ("GAIN", 1.5, "out of range"),
        ("GAIN", -0.01, "out of range"),
        ("COUNT", 1.5, "whole"),
        ("COUNT", 11, "out of range"),
        ("MODE", 3, "out of range"),
        ("NOPE", 1.0, "unknown"),
    ],
)
def test_refused_values_change_nothing(name: str, value: object, fragment: str) -> None:
    reg = registry()
    before = reg.snapshot()
    result = reg.set(name, value)
    assert not result.ok
    assert result.reason is not None and fragment in result.reason
    assert reg.snapshot() == before
    if name in reg:
        assert result.value == before[name]
    else:
        assert math.isnan(result.value)


def test_choice_gap_is_refused() -> None:
    reg = ParameterRegistry([ParamSpec("M", 0, 0, 4, "m", choices={0: "a", 4: "e"})], None)
    result = reg.set("M", 2)
    assert not result.ok and result.reason is not None and "0=a, 4=e" in result.reason
    assert reg.set("M", 4).ok


def test_float32_echo_of_a_bound_is_accepted_as_the_bound() -> None:
    reg = registry()
    echoed = float(np.float32(0.1))
    assert echoed > 0.1  # what a GCS sends back after reading the REAL32 parameter
    result = reg.set("MAX_SMALL", echoed)
    assert result.ok and result.value == 0.1
    assert not reg.set("MAX_SMALL", 0.1001).ok


@given(
    st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(),
        st.text(),
        st.booleans(),
        st.none(),
    )
)
def test_set_never_raises_and_never_leaves_bounds(value: object) -> None:
    reg = registry()
    for name in reg.names():
        result = reg.set(name, value)
        spec = reg.spec(name)
        current = reg.get(name)
        assert result.value == current
        assert spec.min_value <= current <= spec.max_value
        if spec.integer:
            assert current == int(current)


def test_set_many_judges_each_key_and_keeps_order() -> None:
    reg = registry()
    results = reg.set_many({"GAIN": 0.9, "NOPE": 1, "COUNT": 2.5, "LIMIT_N": 10})
    assert [(r.name, r.ok) for r in results] == [
        ("GAIN", True),
        ("NOPE", False),
        ("COUNT", False),
        ("LIMIT_N", True),
    ]
    assert reg.get("GAIN") == 0.9 and reg.get("LIMIT_N") == 10.0 and reg.get("COUNT") == 3.0


def test_validator_sees_the_proposed_set_and_can_refuse() -> None:
    seen: list[tuple[str, float, dict[str, float]]] = []

    def validator(name: str, value: float, proposed: Mapping[str, float]) -> str | None:
        seen.append((name, value, dict(proposed)))
        if proposed["GAIN"] * proposed["LIMIT_N"] > 50.0:
            return "gain x limit over 50"
        return None

    reg = registry(validator=validator)
    results = reg.set_many({"LIMIT_N": 90.0, "GAIN": 0.9})
    assert results[0].ok and not results[1].ok
    assert results[1].reason == "gain x limit over 50"
    assert reg.get("GAIN") == 0.5
    # the second call saw the first key already applied
    assert seen[1] == ("GAIN", 0.9, {**reg.snapshot(), "GAIN": 0.9})


def test_failing_validator_refuses_and_logs(caplog: pytest.LogCaptureFixture) -> None:
    def validator(name: str, value: float, proposed: Mapping[str, float]) -> str | None:
        raise RuntimeError("bug")

    reg = registry(validator=validator)
    with caplog.at_level(logging.ERROR):
        result = reg.set("GAIN", 0.3)
    assert not result.ok and result.reason == "validator failed"
    assert reg.get("GAIN") == 0.5
    assert "validator failed" in caplog.text


def test_observers_see_accepted_changes_only(caplog: pytest.LogCaptureFixture) -> None:
    reg = registry()
    calls: list[tuple[str, float]] = []

    def broken(name: str, value: float) -> None:
        raise RuntimeError("observer bug")

    reg.subscribe(broken)
    unsubscribe = reg.subscribe(lambda n, v: calls.append((n, v)))
    with caplog.at_level(logging.ERROR):
        assert reg.set("GAIN", 0.7).ok  # the broken observer does not undo or raise
    reg.set("GAIN", 7.0)  # refused
    reg.set("GAIN", 0.7)  # no change
    reg.set_many({"COUNT": 4, "LIMIT_N": 2.0})
    assert calls == [("GAIN", 0.7), ("COUNT", 4.0), ("LIMIT_N", 2.0)]
    assert "observer" in caplog.text
    unsubscribe()
    unsubscribe()  # idempotent
    reg.set("GAIN", 0.1)
    assert len(calls) == 3
