"""The building blocks every configuration declaration shares: value types and error wording.

Each section of a configuration file (vehicle, daemon, MQTT, simulator) is a frozen pydantic
dataclass (config `SECTION`): its fields carry the type, the default, the bounds and a
description, and nothing else reads the file. pydantic's own coercions are too lenient for a file
a pilot edits (``"yes"`` for true, ``"50"`` for 50, 1 for true), so the value types below are
strict: a number is a YAML int or float, a flag a YAML boolean, an integer never a float.
`config_problem` turns pydantic's first error (location, input, message) into the parts of the
one-line error "file: key.path: reason, got value" (`allocator.errors.config_error_text`); each
package raises its own error type with them.

This module imports pydantic: `allocator` itself does not import it (``import allocator`` stays
numpy and PyYAML), only `load_vehicle` does, when it reads a file.
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from pydantic import (
    AfterValidator,
    BeforeValidator,
    ConfigDict,
    Field,
    Strict,
    ValidationError,
    ValidationInfo,
)
from pydantic.fields import FieldInfo
from pydantic_core import ErrorDetails

from allocator.errors import NO_VALUE

__all__ = [
    "BASE_DIR",
    "SECTION",
    "ConfigProblem",
    "Flag",
    "Int",
    "Number",
    "Real",
    "RelativePath",
    "Text",
    "config_problem",
]

# extra="forbid": a typo is an error, never a silently ignored key; no NaN or infinity anywhere
# Every section: `@pydantic.dataclasses.dataclass(frozen=True, config=SECTION)` (written out at
# each class: mypy knows a dataclass only by that decorator).
SECTION = ConfigDict(extra="forbid", allow_inf_nan=False)
BASE_DIR = "base_dir"  # validation context key: the directory relative paths start from


Number = Annotated[float, Strict()]  # a YAML int or float; not a bool, not a string
Int = Annotated[int, Strict()]  # not a bool, not a float
Flag = Annotated[bool, Strict()]  # true or false only
Text = Annotated[str, Strict(), Field(min_length=1)]


def _real(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError("must be a finite number")
    return float(value)


# a finite YAML int or float, made a float before its bounds are checked (so an error shows
# the value as the configuration holds it, 3 as 3.0); one wording for every way to be wrong
Real = Annotated[float, BeforeValidator(_real)]


def _relative_to_file(value: Path, info: ValidationInfo) -> Path:
    # paths in a file are relative to that file's directory, not to the daemon's working one
    value = value.expanduser()
    base = (info.context or {}).get(BASE_DIR)
    if value.is_absolute() or base is None:
        return value
    return Path(base) / value


def _path_text(value: object) -> object:
    if isinstance(value, str) and not value:
        raise ValueError("must be a non-empty string")
    if not isinstance(value, str | Path):
        raise ValueError("must be a path (a string)")
    return value


RelativePath = Annotated[Path, BeforeValidator(_path_text), AfterValidator(_relative_to_file)]


@dataclass(frozen=True)
class ConfigProblem:
    """The parts of one configuration error line: key path, reason, offending value."""

    key: str
    reason: str
    value: object


def _item_type(kind: Any) -> Any:
    """The element type of ``tuple[T, ...]`` / ``list[T]`` (or of ``X | None``), else None."""
    for arg in typing.get_args(kind):
        if arg is not Ellipsis and arg is not type(None):
            return arg
    return None


def _field_info(root: type, loc: tuple[int | str, ...]) -> FieldInfo | None:
    """The declaration of the field at `loc` under dataclass `root`, if it is one."""
    info: FieldInfo | None = None
    current: Any = root
    for part in loc:
        if isinstance(part, int):  # an element of a list: its declared element type
            current, info = _item_type(current), None
            continue
        fields = getattr(current, "__pydantic_fields__", None)
        if fields is None:
            current = _item_type(current)  # `Section | None`
            fields = getattr(current, "__pydantic_fields__", None)
        if fields is None or part not in fields:
            return None
        info = fields[part]
        current = info.annotation
    return info


_NO_INPUT = object()


def _number(value: object) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _interval(info: FieldInfo) -> str | None:
    """"[1, 65535]" or "(0, 50]": the bounds a field declares, or None unless it has both."""
    low = high = None
    for item in info.metadata:  # annotated_types.Ge / Gt / Le / Lt, each holding one bound
        for name, mark in (("ge", "["), ("gt", "(")):
            if getattr(item, name, None) is not None:
                low = f"{mark}{_number(getattr(item, name))}"
        for name, mark in (("le", "]"), ("lt", ")")):
            if getattr(item, name, None) is not None:
                high = f"{_number(getattr(item, name))}{mark}"
    return None if low is None or high is None else f"{low}, {high}"


_REASONS = {
    "extra_forbidden": "unknown key",
    "unexpected_keyword_argument": "unknown key",
    "missing": "missing required key",
    "missing_argument": "missing required key",
    "float_type": "must be a number",
    "float_parsing": "must be a number",
    "finite_number": "must be finite",
    "int_type": "must be an integer",
    "int_parsing": "must be an integer",
    "int_from_float": "must be an integer",
    "bool_type": "must be true or false",
    "string_type": "must be a string",
    "string_too_short": "must be a non-empty string",
    "dataclass_type": "must be a mapping",
    "dataclass_args_type": "must be a mapping",
    "dict_type": "must be a mapping",
    "model_type": "must be a mapping",
    "tuple_type": "must be a list",
    "list_type": "must be a list",
    "too_short": "must be a non-empty list",
}
_SIGNS = {"greater_than_equal": ">=", "greater_than": ">", "less_than_equal": "<=",
          "less_than": "<"}


def _reason(error: ErrorDetails) -> str:
    kind = error["type"]
    ctx: dict[str, Any] = dict(error.get("ctx") or {})
    if kind in _REASONS:
        return _REASONS[kind]
    if kind in ("enum", "literal_error"):
        expected = str(ctx.get("expected", "")).replace("'", "").replace(" or ", ", ")
        return f"must be one of {expected}"
    if kind in _SIGNS:
        return f"must be {_SIGNS[kind]} {_number(next(iter(ctx.values())))}"
    message = error["msg"]
    return message.removeprefix("Value error, ")


def _key(loc: tuple[int | str, ...], indexed: bool, prefix: str) -> str:
    key = prefix
    for part in loc:
        if isinstance(part, int):
            if indexed:
                key += f"[{part}]"
        elif part == "[key]":  # pydantic's mark for an error in a mapping's key, not its value
            continue
        else:
            key = f"{key}.{part}" if key else str(part)
    return key or "<root>"


def config_problem(exc: ValidationError, root: type, *, indexed: bool = False,
                   prefix: str = "") -> ConfigProblem:
    """The first of pydantic's errors as the key, reason and value of the one-line error.

    ``indexed`` names list elements in the key (``thrusters[2].f_max_n``); without it list
    indices are left out (``pilot.gcs_system_ids``, got the element): the value shown names
    the offending element. A missing key has no value (`NO_VALUE`).
    """
    error = exc.errors(include_url=False)[0]
    loc = tuple(error["loc"])
    value = error.get("input", _NO_INPUT)
    if error["type"] in ("missing", "missing_argument"):
        value = NO_VALUE
    elif error["type"] in ("dataclass_type", "dataclass_args_type") and isinstance(value, tuple):
        value = None  # pydantic's (args, kwargs) form of an absent section: show nothing
    reason = _reason(error)
    info = _field_info(root, loc)
    interval = _interval(info) if info is not None else None
    if interval is not None and ("than" in error["type"] or error["type"] == "finite_number"):
        # the whole interval, not just the side crossed: one line tells what is allowed
        reason = f"must be in {interval}"
        extra = info.json_schema_extra if info is not None else None
        if isinstance(extra, dict) and "parameter" in extra:
            reason += f" (the range of parameter {extra['parameter']})"
    return ConfigProblem(_key(loc, indexed, prefix), reason, value)
