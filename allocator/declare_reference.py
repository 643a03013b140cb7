"""The Markdown reference of a configuration file, rendered from its declarations.

`render_reference(header, root)` writes one table per section of the file declared by the
pydantic dataclass `root` (`allocator.declare`): each key's type, default, bounds and
description, read from the pydantic JSON schema of the same dataclasses that validate the file,
so a document cannot drift from what the loader accepts (each generated document has a test
comparing the committed file with a fresh rendering). A field typed as a section (a declared
dataclass) gets its own table, and so does a list of sections (``thrusters[]``).

Used for `docs/vehicle-reference.md` (here), `docs/config-reference.md` (`service.config.
reference`) and `docs/sim-config-reference.md` (`simulator.config_reference`).
"""

from __future__ import annotations

import dataclasses
import json
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import TypeAdapter

__all__ = ["render_reference", "vehicle_reference", "write_reference"]

_ROW_HEAD = ["| key | type | default | bounds | description |", "|---|---|---|---|---|"]


def _schema(kind: type) -> dict[str, Any]:
    schema: dict[str, Any] = TypeAdapter(kind).json_schema()
    return schema


def _resolve(prop: dict[str, Any], defs: dict[str, Any]) -> dict[str, Any]:
    ref = prop.get("$ref")
    if ref is None:
        return prop
    return {**defs[ref.rsplit("/", 1)[-1]], **{k: v for k, v in prop.items() if k != "$ref"}}


def _type(prop: dict[str, Any], defs: dict[str, Any]) -> str:
    prop = _resolve(prop, defs)
    if "enum" in prop:
        return " \\| ".join(f"`{v}`" for v in prop["enum"])
    if "const" in prop:
        return f"`{prop['const']}`"
    if "anyOf" in prop:
        return " or ".join(_type(p, defs) for p in prop["anyOf"])
    kind = str(prop.get("type", "any"))
    if kind == "array" and "prefixItems" in prop:
        items = [_type(p, defs) for p in prop["prefixItems"]]
        if len(set(items)) == 1:
            return f"list of {len(items)} {items[0]}s"
        return f"list of {', '.join(items)}"
    if kind == "array":
        return f"list of {_type(prop.get('items', {}), defs)}"
    if prop.get("format") == "path":
        return "path"
    return {"number": "number", "integer": "integer", "boolean": "bool", "string": "string",
            "null": "null", "object": "mapping"}.get(kind, kind)


def _bounds(prop: dict[str, Any], defs: dict[str, Any]) -> str:
    prop = _resolve(prop, defs)
    for inner in prop.get("anyOf", []):  # `T or null`: the bounds of T
        if inner.get("type") != "null":
            return _bounds(inner, defs)
    if prop.get("type") == "array":
        items = prop.get("prefixItems") or [prop.get("items", {})]
        inner = {_bounds(item, defs) for item in items}
        return f"each {inner.pop()}" if len(inner) == 1 and "" not in inner else ""
    low = high = None
    # JSON schema's names, or pydantic's own where a constraint sits on a validated value
    for key, mark in (("minimum", "["), ("ge", "["), ("exclusiveMinimum", "("), ("gt", "(")):
        if key in prop:
            low = (mark, prop[key])
    for key, mark in (("maximum", "]"), ("le", "]"), ("exclusiveMaximum", ")"), ("lt", ")")):
        if key in prop:
            high = (mark, prop[key])
    if low is None and high is None:
        return ""
    low_text = f"{low[0]}{low[1]:g}" if low else "(-inf"
    high_text = f"{high[1]:g}{high[0]}" if high else "inf)"
    return f"{low_text}, {high_text}"


def _default(prop: dict[str, Any]) -> str:
    if "default" not in prop:
        return "required"
    return f"`{json.dumps(prop['default'], ensure_ascii=False)}`"


def _row(key: str, prop: dict[str, Any], defs: dict[str, Any]) -> str:
    description = str(prop.get("description", "")).replace("|", "\\|")
    return (f"| `{key}` | {_type(prop, defs)} | {_default(prop)} | {_bounds(prop, defs)} | "
            f"{description} |")


def _section_of(hint: Any) -> tuple[type, str] | None:
    """(section class, title suffix) of a field typed as a section or a list of sections."""
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return hint, ""
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    if type(None) in typing.get_args(hint) and len(args) == 1:  # an optional section
        return _section_of(args[0])
    if typing.get_origin(hint) is tuple:
        inner = typing.get_args(hint)[0]
        if isinstance(inner, type) and dataclasses.is_dataclass(inner):
            return inner, "[]"
    return None


def _rows(name: str, kind: type, out: list[str], nested: Mapping[tuple[str, str], type],
          not_keys: frozenset[tuple[str, str]]) -> None:
    schema = _schema(kind)
    defs = schema.get("$defs", {})
    rows: list[str] = []
    inner: list[tuple[str, type]] = []
    for key, prop in schema["properties"].items():
        if (name, key) in not_keys:
            continue
        if (name, key) in nested:
            inner.append((f"{name}.{key}", nested[(name, key)]))
            continue
        rows.append(_row(key, prop, defs))
    out.append(f"\n## `{name}:`\n")
    out.append(str(schema.get("description", "")).replace("\n", " ") + "\n")
    out.extend(_ROW_HEAD)
    out.extend(rows)
    for section_name, section_kind in inner:
        _rows(section_name, section_kind, out, nested, not_keys)


def render_reference(header: str, root: type, *,
                     nested: Mapping[tuple[str, str], type] | None = None,
                     not_keys: frozenset[tuple[str, str]] = frozenset(),
                     skip: frozenset[str] = frozenset(),
                     sections: tuple[tuple[str, type], ...] = ()) -> str:
    """The Markdown reference of every key of the file declared by dataclass `root`.

    `nested`: (section, key) pairs the file spells as a mapping of their own, with the
    dataclass declaring it; `not_keys`: (section, key) pairs that are not keys of the file
    (filled in by the loader); `skip`: top-level keys left out of the top table (`sections`
    gives their tables instead, rendered last).
    """
    nested = nested or {}
    out = [header]
    top = _schema(root)
    defs = top.get("$defs", {})
    hints = typing.get_type_hints(root, include_extras=False)
    out.append("## Top level\n")
    out.extend(_ROW_HEAD)
    for key, prop in top["properties"].items():
        if key in skip or _section_of(hints.get(key)) is not None:
            continue  # a section: its own table below
        out.append(_row(key, prop, defs))
    for key, hint in hints.items():
        section = _section_of(hint)
        if section is not None:
            _rows(f"{key}{section[1]}", section[0], out, nested, not_keys)
    for key, kind in sections:
        _rows(key, kind, out, nested, not_keys)
    return "\n".join(out) + "\n"


_VEHICLE_HEADER = """\
# Vehicle file reference

Generated from the declarations in `allocator/vehicle_file.py` by `make config-reference`; do
not edit by hand. An unknown key, a wrong type or a value out of bounds is refused with one line
naming the file, the key and the value. Beyond each key: thruster names and channels are
unique, every thruster is in exactly one subsystem, no DOF is in two, each subsystem's
thrusters can produce each of its DOFs independently, `pwm` is ordered min < neutral < max and
`supply_voltage_v` lies within the thrust table's voltages.
"""


def vehicle_reference() -> str:
    """The Markdown reference of the vehicle file (`docs/vehicle-reference.md`)."""
    from allocator.vehicle_file import VehicleFile

    return render_reference(_VEHICLE_HEADER, VehicleFile)


def write_reference(path: Path, text: str) -> None:
    """Write a rendered reference to `path`."""
    path.write_text(text, encoding="utf-8")


if __name__ == "__main__":
    import sys

    write_reference(Path(sys.argv[1]) if len(sys.argv) > 1 else
                    Path("docs/vehicle-reference.md"), vehicle_reference())
