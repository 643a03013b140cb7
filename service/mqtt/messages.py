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

from service.params.registry import ParameterRegistry, SetResult

__all__ = [
    "REQUEST_ID_KEY",
    "MqttTopics",
    "TuningOutcome",
    "apply_tuning_request",
    "params_payload",
    "request_byte_limit",
    "to_json_bytes",
]

REQUEST_ID_KEY = "_id"
"""Optional key of a tuning request, echoed as ``id`` in its result (parameter names never
start with ``_``)."""

_MAX_JSON_DEPTH = 32
_MAX_REQUEST_ID_LEN = 64
# A request setting every parameter fits in 256 bytes per key (a 16-character name, a long
# float, pretty-printing) plus 1 KiB (braces, the request id). Anything larger cannot be a
# legitimate request and is refused before it is parsed.
_BYTES_PER_KEY = 256
_BYTES_OVERHEAD = 1024


_RETAINED = (
    "refused: retained request (it would apply again on every reconnect); publish it with "
    "retain off, and clear the retained one with an empty retained message"
)


def request_byte_limit(n_parameters: int, max_payload_bytes: int) -> int:
    """Largest ``tuning/set`` payload read, bytes: ``max_payload_bytes`` or, when smaller,
    1 KiB + 256 B per parameter (e.g. 9,216 bytes for 32 parameters)."""
    return min(max_payload_bytes, _BYTES_OVERHEAD + _BYTES_PER_KEY * n_parameters)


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
    every reconnect), payloads over :func:`request_byte_limit`, invalid UTF-8 or JSON, anything
    but a non-empty JSON object, and objects with more keys than there are parameters (no
    valid request names a parameter twice). Otherwise every key is judged on its own by the
    registry. The work is bounded by the byte limit: a rejected request is never judged key by
    key and its reply stays small.
    """
    if not isinstance(payload, bytes | bytearray):
        return _rejected(None, "payload must be a JSON object")
    n_parameters = len(registry.names())
    limit = request_byte_limit(n_parameters, max_payload_bytes)
    if len(payload) > limit:
        return _rejected(None, f"payload over {limit} bytes")
    try:
        request = json.loads(bytes(payload).decode("utf-8"))
    except (ValueError, RecursionError) as exc:  # UnicodeDecodeError is a ValueError
        error: str | None = f"not valid JSON: {str(exc)[:80]}"
        request = None
    else:
        error = None if isinstance(request, dict) else "payload must be a JSON object"
    request_id = _request_id(request.pop(REQUEST_ID_KEY, None)) if error is None else None
    if retained:  # first reason given, whatever else is wrong: it is the one to fix first
        return _rejected(request_id, _RETAINED)
    if error is not None:
        return _rejected(None, error)
    assert isinstance(request, dict)
    if not request:
        return _rejected(request_id, "no parameters in request")
    if len(request) > n_parameters:
        return _rejected(
            request_id, f"{len(request)} keys, more than the {n_parameters} parameters"
        )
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
    serialisable) or ValueError (nested deeper than 32) otherwise.

    Plain data (str keys; str, int, finite float, bool, None values) goes straight to the C
    encoder, which gives the same text: the conversion walk, several times the encoder's cost
    for the parameter table, runs only when the encoder refuses (NaN, an array, an enum, a
    depth it cannot check)."""
    if _plain(obj, 0):
        try:
            return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()
        except ValueError:  # NaN or inf: the walk turns them into null
            pass
    return json.dumps(_jsonable(obj, 0), separators=(",", ":"), allow_nan=False).encode()


_PLAIN_LEAVES = (str, int, float, type(None))


def _plain(obj: object, depth: int) -> bool:
    """Whether ``obj`` is dicts with str keys and lists of str, int, float, bool or None only,
    no deeper than the walk allows (so the C encoder writes what the walk would)."""
    if type(obj) in _PLAIN_LEAVES or type(obj) is bool:
        return True
    if depth >= _MAX_JSON_DEPTH:
        return False
    if type(obj) is dict:
        return all(type(k) is str and _plain(v, depth + 1) for k, v in obj.items())
    if type(obj) is list:
        return all(_plain(v, depth + 1) for v in obj)
    return False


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
