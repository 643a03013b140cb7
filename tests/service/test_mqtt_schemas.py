"""The shipped MQTT payload schemas: fresh, and what the daemon sends and accepts fits them."""

from __future__ import annotations

import json
import time
from importlib import resources
from pathlib import Path

import pytest
from pydantic import ValidationError

from allocator.vehicle_config import load_vehicle
from service.assist import AxisReading, GuardAxis
from service.daemon.assists import DaemonAssists
from service.mqtt.messages import apply_tuning_request, params_payload
from service.mqtt.payloads import (
    SCHEMAS,
    AssistPayload,
    ParamsPayload,
    TuningRequest,
    TuningResult,
    schema_texts,
)
from service.params.registry import ParameterRegistry, ParamSpec


def registry() -> ParameterRegistry:
    return ParameterRegistry(
        [ParamSpec("GAIN", 0.5, 0.0, 1.0, "g"),
         ParamSpec("MODE", 1, 0, 2, "m", choices={0: "a", 1: "b", 2: "c"})],
        None,
    )


def test_shipped_schemas_are_fresh() -> None:
    shipped = resources.files("service.mqtt") / "schemas"
    for name, text in schema_texts().items():
        assert (shipped / name).read_text(encoding="utf-8") == text, (
            f"{name}: run `make mqtt-schemas` and commit the result")
    assert sorted(p.name for p in shipped.iterdir() if p.name.endswith(".json")) == sorted(
        f"{stem}.json" for stem in SCHEMAS)


def test_every_schema_is_a_closed_or_typed_object() -> None:
    for text in schema_texts().values():
        schema = json.loads(text)
        assert schema["type"] == "object" and "properties" in schema


@pytest.mark.parametrize(
    "request_bytes",
    [b'{"_id": 7, "GAIN": 0.2, "MODE": 5}', b'{"GAIN": 2}', b'"GAIN"', b'{"_id": "x"}', b"{"],
)
def test_every_tuning_result_fits_its_schema(request_bytes: bytes) -> None:
    outcome = apply_tuning_request(request_bytes, registry(), max_payload_bytes=1024,
                                   retained=False)
    result = TuningResult.model_validate_json(outcome.reply)
    assert result.ok is (outcome.error is None and all(r.ok for r in outcome.results))
    assert (result.error is None) is (outcome.error is None)


def test_params_payload_fits_its_schema() -> None:
    params = ParamsPayload.model_validate_json(params_payload(registry()))
    assert params.values == {"GAIN": 0.5, "MODE": 1}
    assert params.specs["MODE"].choices == {"0": "a", "1": "b", "2": "c"}
    assert params.specs["GAIN"].choices is None


def test_request_schema_takes_numbers_and_an_id_and_refuses_the_rest() -> None:
    request = TuningRequest.model_validate_json(b'{"PILOT_EXPO": 0.3, "THR5_FMAX": 45, "_id": 1}')
    assert request.request_id == 1 and request.model_extra == {"PILOT_EXPO": 0.3, "THR5_FMAX": 45}
    too_long_id = b'{"_id": "' + b"x" * 65 + b'"}'
    for bad in (b'{"PILOT_EXPO": "0.3"}', b'{"PILOT_EXPO": true}', too_long_id):
        with pytest.raises(ValidationError):
            TuningRequest.model_validate_json(bad)


def test_the_assists_status_fits_the_telemetry_schema_before_and_after_a_trip() -> None:
    vehicle = load_vehicle(Path(__file__).resolve().parents[2] / "config" / "bluerov2.yaml")
    assists = DaemonAssists(vehicle, {"AS_GUARD_SWING": 4.0}, lambda severity, text: None)
    assert assists.controller.guard.config.hold_swings == 4  # seeded from the parameters
    before = AssistPayload.model_validate_json(json.dumps(assists.status()))
    assert before.guard.last_axis is None and before.guard.trips.yaw == 0
    t = time.monotonic()
    for k in range(100):  # a saturated yaw moment reversing at 4 Hz, for 2 s
        side = 1.0 if (k // 6) % 2 == 0 else -1.0
        assists.controller.guard.update(t + 0.02 * k,
                                        {GuardAxis.YAW: AxisReading(15.0 * side, 15.0)})
    after = AssistPayload.model_validate_json(json.dumps(assists.status()))
    assert after.guard.trips.yaw == 1 and after.guard.tripped == "yaw"
    assert after.guard.last_axis == "yaw" and after.guard.last_criterion == "saturated_reversals"
