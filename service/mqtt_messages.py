"""What goes over MQTT: topic names and JSON payloads (schemas in docs/mqtt.md).

Pure functions, no I/O, so the wire format is testable without a broker.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import numbers
import re
from collections.abc import Mapping

from service.params import ParameterRegistry, SetResult

__all__ = [
    "REQUEST_ID_KEY",
    "MqttTopics",
    "TuningOutcome",
    "apply_tuning_request",
    "params_payload",
    "to_json_bytes",
]

REQUEST_ID_KEY = "_id"
"""Optional key of a tuning request, echoed as ``id`` in its result (parameter names never
start with ``_``)."""

_MAX_JSON_DEPTH = 32
_MAX_REQUEST_ID_LEN = 64


@dataclasses.dataclass(frozen=True)
class MqttTopics:
    """The full topic names of one vehicle."""

    prefix: str
    state: str
    telemetry: str
    params: str
    tuning_set: str
    tuning_result: str

    @classmethod
    def for_vehicle(cls, prefix_template: str, vehicle_name: str) -> MqttTopics:
        """Topics for ``vehicle_name`` in ``prefix_template`` (``{vehicle}`` is replaced by the
        name with every character other than ``A-Za-z0-9._-`` turned into ``_``)."""
        slug = re.sub(r"[^A-Za-z0-9._-]", "_", vehicle_name) or "_"
        prefix = prefix_template.replace("{vehicle}", slug)
        return cls(
            prefix,
            f"{prefix}state",
            f"{prefix}telemetry/allocation",
            f"{prefix}params",
            f"{prefix}tuning/set",
            f"{prefix}tuning/result",
        )


@dataclasses.dataclass(frozen=True)
class TuningOutcome:
    """The ``tuning/result`` payload of one request and what happened.

    ``error`` is set when the whole payload was rejected (nothing applied)."""

    reply: bytes
    error: str | None
    results: tuple[SetResult, ...] = ()

    @property
    def accepted(self) -> int:
        """Number of keys applied."""
        return sum(r.ok for r in self.results)


def apply_tuning_request(
    payload: object, registry: ParameterRegistry, *, max_payload_bytes: int, retained: bool
) -> TuningOutcome:
    """Parse one ``tuning/set`` payload and apply it through ``registry.set_many``.

    Rejected whole (nothing changes): retained messages (a stale request must not re-apply on
    every reconnect), payloads over ``max_payload_bytes``, invalid UTF-8 or JSON, anything but a
    non-empty JSON object. Otherwise every key is judged on its own by the registry.
    """
    if retained:
        return _rejected(None, "retained tuning requests are ignored")
    if not isinstance(payload, bytes | bytearray):
        return _rejected(None, "payload must be a JSON object")
    if len(payload) > max_payload_bytes:
        return _rejected(None, f"payload over {max_payload_bytes} bytes")
    try:
        request = json.loads(bytes(payload).decode("utf-8"))
    except (ValueError, RecursionError) as exc:  # UnicodeDecodeError is a ValueError
        return _rejected(None, f"not valid JSON: {str(exc)[:80]}")
    if not isinstance(request, dict):
        return _rejected(None, "payload must be a JSON object")
    request_id = _request_id(request.pop(REQUEST_ID_KEY, None))
    if not request:
        return _rejected(request_id, "no parameters in request")
    results = tuple(registry.set_many(request))
    body: dict[str, object] = {
        "ok": all(r.ok for r in results),
        "results": {r.name: _result_json(r) for r in results},
    }
    if request_id is not None:
        body["id"] = request_id
    return TuningOutcome(to_json_bytes(body), None, results)


def params_payload(registry: ParameterRegistry) -> bytes:
    """The retained ``params`` payload: current values and each parameter's spec."""
    values: dict[str, object] = {}
    specs: dict[str, object] = {}
    for name, value in registry.snapshot().items():
        spec = registry.spec(name)
        values[name] = int(value) if spec.integer else value
        entry: dict[str, object] = {
            "default": spec.default,
            "min": spec.min_value,
            "max": spec.max_value,
            "integer": spec.integer,
            "description": spec.description,
        }
        if spec.choices is not None:
            entry["choices"] = {str(k): v for k, v in sorted(spec.choices.items())}
        specs[name] = entry
    return to_json_bytes({"values": values, "specs": specs})


def to_json_bytes(obj: object) -> bytes:
    """Compact UTF-8 JSON of ``obj``. Numpy arrays and scalars, enums and objects with a
    ``to_json_dict()`` method are converted; NaN and inf become null. TypeError (not
    serialisable) or ValueError (nested deeper than 32) otherwise."""
    return json.dumps(_jsonable(obj, 0), separators=(",", ":"), allow_nan=False).encode()


def _request_id(raw: object) -> str | int | None:
    if isinstance(raw, bool) or not isinstance(raw, str | int):
        return None
    return raw[:_MAX_REQUEST_ID_LEN] if isinstance(raw, str) else raw


def _rejected(request_id: str | int | None, error: str) -> TuningOutcome:
    body: dict[str, object] = {"ok": False, "error": error, "results": {}}
    if request_id is not None:
        body["id"] = request_id
    return TuningOutcome(to_json_bytes(body), error)


def _result_json(result: SetResult) -> dict[str, object]:
    entry: dict[str, object] = {"ok": result.ok, "value": result.value}
    if result.reason is not None:
        entry["reason"] = result.reason
    return entry


def _jsonable(obj: object, depth: int) -> object:
    if depth > _MAX_JSON_DEPTH:
        raise ValueError("nested too deeply")
    if obj is None or isinstance(obj, bool | int | str):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, enum.Enum):
        return _jsonable(obj.value, depth + 1)
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v, depth + 1) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v, depth + 1) for v in obj]
    for method in ("to_json_dict", "tolist"):  # Allocation; numpy arrays and scalars
        convert = getattr(obj, method, None)
        if callable(convert):
            return _jsonable(convert(), depth + 1)
    if isinstance(obj, numbers.Real):
        return _jsonable(float(obj), depth + 1)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")
