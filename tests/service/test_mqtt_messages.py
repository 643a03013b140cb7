"""The MQTT wire format without a broker: topics, JSON conversion, tuning requests."""

from __future__ import annotations

import enum
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from service.mqtt import messages
from service.mqtt.messages import (
    MqttTopics,
    apply_tuning_request,
    params_payload,
    to_json_bytes,
)
from service.params.registry import ParameterRegistry, ParamSpec


class Mode(enum.Enum):
    EXACT = "exact"


class WithJsonDict:
    def to_json_dict(self) -> dict[str, object]:
        return {"scale": np.float32(0.5), "pwm_us": np.array([1500, 1600], dtype=np.int64)}


def registry() -> ParameterRegistry:
    return ParameterRegistry(
        [
            ParamSpec("GAIN", 0.5, 0.0, 1.0, "g"),
            ParamSpec("MODE", 1, 0, 2, "m", choices={2: "c", 0: "a", 1: "b"}),
        ],
        None,
    )


def test_topics_for_a_vehicle() -> None:
    topics = MqttTopics.for_vehicle("fleet/a/{vehicle}/", "BlueROV2 Heavy+#/")
    assert topics.prefix == "fleet/a/BlueROV2_Heavy___/"
    assert topics.telemetry == "fleet/a/BlueROV2_Heavy___/telemetry/allocation"
    assert topics.tuning_set.endswith("/tuning/set") and topics.state.endswith("/state")
    assert MqttTopics.for_vehicle("rov/{vehicle}/", "").prefix == "rov/_/"


def test_json_conversion() -> None:
    data = {
        "a": np.array([[1.0, np.nan], [np.inf, 2.0]]),
        "b": np.bool_(True),
        "c": Mode.EXACT,
        "d": WithJsonDict(),
        "e": (1, -math.inf),
        3: None,
    }
    assert json.loads(to_json_bytes(data)) == {
        "a": [[1.0, None], [None, 2.0]],
        "b": True,
        "c": "exact",
        "d": {"scale": 0.5, "pwm_us": [1500, 1600]},
        "e": [1, None],
        "3": None,
    }
    with pytest.raises(TypeError):
        to_json_bytes({"x": object()})
    deep: list[object] = []
    for _ in range(40):
        deep = [deep]
    with pytest.raises(ValueError, match="deeply"):
        to_json_bytes(deep)


_LEAVES = st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.text(max_size=8) | \
    st.floats(allow_nan=True, allow_infinity=True) | st.builds(np.float64, st.floats())
_TREES = st.recursive(_LEAVES, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
    st.text(max_size=6), inner, max_size=4), max_leaves=30)


@settings(max_examples=300, deadline=None)
@given(data=_TREES)
def test_plain_data_goes_straight_to_the_encoder_with_the_walks_text(data: object) -> None:
    """The encoder's shortcut writes exactly what the conversion walk writes (NaN and inf as
    null, numpy scalars as numbers), for any tree of lists, str-keyed dicts and leaves."""
    walked = json.dumps(messages._jsonable(data, 0), separators=(",", ":"),
                        allow_nan=False).encode()
    assert to_json_bytes(data) == walked


def test_params_payload() -> None:
    body = json.loads(params_payload(registry()))
    assert body["values"] == {"GAIN": 0.5, "MODE": 1}
    assert isinstance(body["values"]["MODE"], int)
    assert body["specs"]["GAIN"] == {
        "default": 0.5,
        "min": 0.0,
        "max": 1.0,
        "integer": False,
        "description": "g",
    }
    assert list(body["specs"]["MODE"]["choices"]) == ["0", "1", "2"]


def test_request_applied_per_key_with_id() -> None:
    reg = registry()
    outcome = apply_tuning_request(
        b'{"_id": 7, "GAIN": 0.2, "MODE": 5}', reg, max_payload_bytes=1024, retained=False
    )
    assert outcome.error is None and outcome.accepted == 1
    assert json.loads(outcome.reply) == {
        "ok": False,
        "id": 7,
        "results": {
            "GAIN": {"ok": True, "value": 0.2},
            "MODE": {"ok": False, "value": 1.0, "reason": "out of range [0, 2]"},
        },
    }
    assert reg.get("GAIN") == 0.2


@pytest.mark.parametrize(
    ("payload", "retained", "fragment"),
    [
        (b'{"GAIN": 0.2}', True, "retained"),
        ("text", False, "JSON object"),
        pytest.param(b"x" * 20000, False, "payload over", id="too-large"),
        pytest.param(b"[" * 400 + b"]" * 400, False, "JSON object", id="nested-list"),
        (b'"GAIN"', False, "JSON object"),
        (b'{"_id": "only an id"}', False, "no parameters"),
    ],
)
def test_rejected_requests_change_nothing(payload: object, retained: bool, fragment: str) -> None:
    reg = registry()
    outcome = apply_tuning_request(payload, reg, max_payload_bytes=10000, retained=retained)
    assert outcome.error is not None and fragment in outcome.error
    assert json.loads(outcome.reply)["ok"] is False
    assert reg.snapshot() == {"GAIN": 0.5, "MODE": 1.0}


def many(n: int) -> ParameterRegistry:
    return ParameterRegistry([ParamSpec(f"P{i}", 0.0, 0.0, 1.0, "p") for i in range(n)], None)


def test_byte_limit_follows_the_parameter_count() -> None:
    # 2 parameters: 1 KiB + 2 x 256 B, below the configured 10,000
    outcome = apply_tuning_request(b"x" * 1537, registry(), max_payload_bytes=10000, retained=False)
    assert outcome.error == "payload over 1536 bytes"
    outcome = apply_tuning_request(b"x" * 1537, many(2), max_payload_bytes=1000, retained=False)
    assert outcome.error == "payload over 1000 bytes"  # the configured bound, when smaller


def test_deep_json_is_refused_not_raised() -> None:
    # 40 parameters allow 11,264 bytes: enough for 4,000 nested lists (RecursionError inside)
    payload = b"[" * 4000 + b"]" * 4000
    outcome = apply_tuning_request(payload, many(40), max_payload_bytes=65536, retained=False)
    assert outcome.error is not None and "not valid JSON" in outcome.error


def test_more_keys_than_parameters_refused_whole() -> None:
    reg = registry()
    request = {"GAIN": 0.1, "MODE": 2, "EXTRA": 1, "_id": "k"}
    outcome = apply_tuning_request(
        json.dumps(request).encode(), reg, max_payload_bytes=10000, retained=False
    )
    assert outcome.error == "3 keys, more than the 2 parameters"
    assert outcome.results == () and json.loads(outcome.reply)["id"] == "k"
    assert reg.snapshot() == {"GAIN": 0.5, "MODE": 1.0}  # not even the valid keys applied


def test_rejected_request_echoes_a_usable_id() -> None:
    outcome = apply_tuning_request(
        b'{"_id": "' + b"x" * 100 + b'"}', registry(), max_payload_bytes=1024, retained=False
    )
    assert json.loads(outcome.reply)["id"] == "x" * 64
    outcome = apply_tuning_request(
        b'{"_id": true, "GAIN": 0.3}', registry(), max_payload_bytes=1024, retained=False
    )
    assert "id" not in json.loads(outcome.reply)
