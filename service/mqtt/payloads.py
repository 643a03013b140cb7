"""The JSON payloads on MQTT, declared: the source of the shipped schemas.

`service/mqtt/schemas/*.json` (package data) are generated from these models by
`write_schemas` (`make mqtt-schemas`); a test checks the shipped files against a fresh
generation and validates what the daemon publishes and accepts with the same models. A client
(a laptop's tuning tool, a fleet dashboard) validates against the JSON files; nothing here runs
on the daemon's hot path (`service.mqtt.messages` builds the payloads).

The ``state`` topic carries no JSON: the bare bytes ``online`` or ``offline``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictFloat, StrictInt

__all__ = [
    "SCHEMAS",
    "AssistPayload",
    "GuardPayload",
    "ParamsPayload",
    "SupplyPayload",
    "TelemetryPayload",
    "TuningRequest",
    "TuningResult",
    "schema_texts",
    "write_schemas",
]

_CLOSED = ConfigDict(extra="forbid", strict=True)
RequestId = Annotated[str, Field(max_length=64)] | StrictInt
Value = StrictInt | StrictFloat


class TuningRequest(BaseModel):
    """``tuning/set``: parameter names and numbers, optionally ``_id`` (echoed as ``id``)."""

    # every other key is a parameter name; the daemon judges each one on its own
    model_config = ConfigDict(extra="allow", strict=True, populate_by_name=True)
    __pydantic_extra__: dict[str, Value] = Field(init=False)
    request_id: RequestId | None = Field(
        default=None, alias="_id", description="echoed as `id` in the result (<= 64 chars)")


class KeyResult(BaseModel):
    """What became of one key of a request."""

    model_config = _CLOSED
    ok: StrictBool = Field(description="applied")
    value: Value | None = Field(
        description="the parameter's value after the request (null for an unknown name)")
    reason: str | None = Field(default=None, description="why it was refused")


class TuningResult(BaseModel):
    """``tuning/result``: the outcome of one request (``error``: rejected whole)."""

    model_config = _CLOSED
    ok: StrictBool = Field(description="every key applied")
    id: RequestId | None = Field(default=None, description="the request's `_id`")
    error: str | None = Field(default=None, description="why the whole request was rejected")
    results: dict[str, KeyResult] = Field(description="per key, by parameter name")


class ParamSpecPayload(BaseModel):
    """One parameter's declaration."""

    model_config = _CLOSED
    default: Value
    min: Value
    max: Value
    integer: StrictBool
    description: str
    choices: dict[str, str] | None = Field(default=None, description="enumerations only")


class ParamsPayload(BaseModel):
    """``params`` (retained): every parameter's value and declaration."""

    model_config = _CLOSED
    values: dict[str, Value]
    specs: dict[str, ParamSpecPayload]


class SupplyPayload(BaseModel):
    """The supply voltage the thruster curve is read at, and the battery telemetry behind it."""

    model_config = ConfigDict(extra="allow", strict=True)
    voltage_v: Value = Field(description="the voltage in use, V")
    source: Literal["config", "telemetry", "fallback"] = Field(description=(
        "config: SUPPLY_V (BATT_FOLLOW 0); telemetry: the autopilot's battery voltage, filtered; "
        "fallback: SUPPLY_V, the telemetry is stale or absent"))
    follow: StrictBool = Field(description="BATT_FOLLOW")
    measured_v: Value | None = Field(description="the filtered measurement, V (null: none yet)")
    measured_age_s: Value | None = Field(description="age of the last accepted sample, s")


GuardAxisName = Literal["depth", "roll", "pitch", "yaw"]


class GuardTrips(BaseModel):
    """Oscillation-guard trips per axis since the daemon started."""

    model_config = _CLOSED
    depth: StrictInt = Field(ge=0)
    roll: StrictInt = Field(ge=0)
    pitch: StrictInt = Field(ge=0)
    yaw: StrictInt = Field(ge=0)


class GuardPayload(BaseModel):
    """The assists' oscillation guard (``service.assist.guard``, parameters ``AS_GUARD*``)."""

    model_config = _CLOSED
    enabled: StrictBool = Field(description="AS_GUARD")
    trips: GuardTrips
    tripped: GuardAxisName | None = Field(description=(
        "the axis whose oscillation dropped the assists to MANUAL, until the next mode request "
        "(null: no trip in force)"))
    last_axis: GuardAxisName | None = Field(description="the latest trip's axis (null: none)")
    last_criterion: Literal["saturated_reversals", "hold_swing"] | None = Field(description=(
        "saturated_reversals: the correction reversing at its bound; hold_swing: the held "
        "value swinging beyond its bound"))
    last_age_s: Value | None = Field(description="time since the latest trip, s")
    last_time_unix: Value | None = Field(description="the latest trip, s since the epoch")


class AssistPayload(BaseModel):
    """The pilot assists (the status file's ``assist``); only the mode and the guard are
    declared, the other keys (depth, targets, stream requests, counters) are as there."""

    model_config = ConfigDict(extra="allow", strict=True)
    mode: Literal["MANUAL", "STABILIZE", "DEPTH HOLD"]
    custom_mode: StrictInt = Field(description="ArduSub's number: 19, 0 or 2")
    guard: GuardPayload


class TelemetryPayload(BaseModel):
    """``telemetry/allocation``: the daemon's status snapshot plus ``seq`` and ``t_unix_s``.

    Only the top level is declared; the nested counters are those of the status file."""

    model_config = ConfigDict(extra="allow", strict=True)
    seq: StrictInt = Field(ge=0, description="increments per message: a gap means drops")
    t_unix_s: Value = Field(description="time of the sample, s since the epoch")
    version: str
    armed: StrictBool
    failsafe: StrictBool
    output_mode: str
    preflight: dict[str, Any]
    pilot: dict[str, Any] = Field(description=(
        "stick counters, the pilot gain in force (`gain`, `gain_limits`), the daemon's buttons "
        "and their press counters"))
    supply: SupplyPayload
    assist: AssistPayload
    allocation: dict[str, Any] | None


SCHEMAS: dict[str, type[BaseModel]] = {
    "tuning-set": TuningRequest,
    "tuning-result": TuningResult,
    "params": ParamsPayload,
    "telemetry-allocation": TelemetryPayload,
}
"""Schema file stem -> the model it is generated from (the topic, `/` spelled `-`)."""


def schema_texts() -> dict[str, str]:
    """File name -> JSON schema text (draft 2020-12, as pydantic writes it)."""
    return {
        f"{stem}.json": json.dumps(model.model_json_schema(by_alias=True), indent=2,
                                   sort_keys=True, ensure_ascii=False) + "\n"
        for stem, model in SCHEMAS.items()
    }


def write_schemas(directory: Path) -> None:
    """Write every schema into `directory` (the package's `service/mqtt/schemas`)."""
    directory.mkdir(parents=True, exist_ok=True)
    for name, text in schema_texts().items():
        (directory / name).write_text(text, encoding="utf-8")


if __name__ == "__main__":
    write_schemas(Path(__file__).resolve().parent / "schemas")
