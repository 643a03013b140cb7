"""The reference of the daemon configuration, generated from its declarations.

`config_reference()` renders `docs/config-reference.md` (`make config-reference`): one table per
section with each key's type, default, bounds and description, read from the pydantic JSON
schema of the same dataclasses that validate the file, so the document cannot drift from what
the daemon accepts (a test compares the committed file with a fresh rendering).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, get_type_hints

from pydantic import TypeAdapter

from service.config.daemon_config import DaemonFile, FullStick
from service.config.pilot_controls import GainConfig
from service.mqtt.config import MqttConfig

__all__ = ["config_reference", "write_config_reference"]

_HEADER = """\
# Daemon configuration reference

Generated from the declarations in `service/config/daemon_config.py` and
`service/mqtt/config.py` by `make config-reference`; do not edit by hand. Every key is optional
except `vehicle`; an unknown key, a wrong type or a value out of bounds stops the daemon with one
line naming the file, the key and the value. Relative paths are relative to the file's directory.
A key that seeds a tunable parameter is bounded by that parameter's range.
"""

# sections the file spells differently from the field they fill
_NESTED: dict[tuple[str, str], type] = {("pilot", "full_stick"): FullStick,
                                         ("pilot", "gain"): GainConfig}
_NOT_KEYS = {("mqtt", "source")}  # filled in by the loader, refused in the file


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
    if "anyOf" in prop:
        return " or ".join(_type(p, defs) for p in prop["anyOf"])
    kind = str(prop.get("type", "any"))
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
        inner = _bounds(prop.get("items", {}), defs)
        return f"each {inner}" if inner else ""
    low = ("[", prop["minimum"]) if "minimum" in prop else (
        ("(", prop["exclusiveMinimum"]) if "exclusiveMinimum" in prop else None)
    high = ("]", prop["maximum"]) if "maximum" in prop else (
        (")", prop["exclusiveMaximum"]) if "exclusiveMaximum" in prop else None)
    if low is None and high is None:
        return ""
    low_text = f"{low[0]}{low[1]:g}" if low else "(-inf"
    high_text = f"{high[1]:g}{high[0]}" if high else "inf)"
    return f"{low_text}, {high_text}"


def _default(prop: dict[str, Any], defs: dict[str, Any]) -> str:
    if "default" not in prop:
        return "required"
    return f"`{json.dumps(prop['default'], ensure_ascii=False)}`"


def _rows(name: str, kind: type, out: list[str]) -> None:
    schema = _schema(kind)
    defs = schema.get("$defs", {})
    rows: list[str] = []
    nested: list[tuple[str, type]] = []
    for key, prop in schema["properties"].items():
        if (name, key) in _NOT_KEYS:
            continue
        if (name, key) in _NESTED:
            nested.append((f"{name}.{key}", _NESTED[(name, key)]))
            continue
        description = str(prop.get("description", "")).replace("|", "\\|")
        rows.append(f"| `{key}` | {_type(prop, defs)} | {_default(prop, defs)} | "
                    f"{_bounds(prop, defs)} | {description} |")
    out.append(f"\n## `{name}:`\n")
    out.append(str(schema.get("description", "")).replace("\n", " ") + "\n")
    out.append("| key | type | default | bounds | description |")
    out.append("|---|---|---|---|---|")
    out.extend(rows)
    for section_name, section_kind in nested:
        _rows(section_name, section_kind, out)


def config_reference() -> str:
    """The Markdown reference of every key of the daemon configuration file."""
    out = [_HEADER]
    top = _schema(DaemonFile)
    defs = top["$defs"]
    out.append("## Top level\n")
    out.append("| key | type | default | bounds | description |")
    out.append("|---|---|---|---|---|")
    sections: list[tuple[str, type]] = [("mqtt", MqttConfig)]
    for key, prop in top["properties"].items():
        if "$ref" in prop and "properties" in _resolve(prop, defs):
            continue  # a section: its own table below
        if key == "mqtt":
            continue
        out.append(f"| `{key}` | {_type(prop, defs)} | {_default(prop, defs)} | "
                   f"{_bounds(prop, defs)} | {prop.get('description', '')} |")
    for key, kind in get_type_hints(DaemonFile).items():
        if isinstance(kind, type) and dataclasses.is_dataclass(kind):
            _rows(key, kind, out)
    for key, kind in sections:
        _rows(key, kind, out)
    return "\n".join(out) + "\n"


def write_config_reference(path: Path) -> None:
    """Write the reference to `path` (the repository's `docs/config-reference.md`)."""
    path.write_text(config_reference(), encoding="utf-8")


if __name__ == "__main__":
    import sys

    write_config_reference(Path(sys.argv[1]) if len(sys.argv) > 1 else
                           Path("docs/config-reference.md"))
